package astrosins;

import java.io.File;
import java.io.IOException;
import java.io.StringReader;
import java.nio.file.Files;
import java.nio.file.Path;
import java.util.List;
import java.util.Locale;

import org.hipparchus.geometry.euclidean.threed.Rotation;
import org.hipparchus.geometry.euclidean.threed.Vector3D;
import org.orekit.data.DataContext;
import org.orekit.data.DataSource;
import org.orekit.data.DirectoryCrawler;
import org.orekit.files.ccsds.ndm.ParserBuilder;
import org.orekit.files.ccsds.ndm.adm.aem.Aem;
import org.orekit.files.ccsds.ndm.adm.aem.AemMetadata;
import org.orekit.files.ccsds.ndm.adm.aem.AemSegment;
import org.orekit.time.AbsoluteDate;
import org.orekit.time.TimeScale;
import org.orekit.utils.TimeStampedAngularCoordinates;

/**
 * Reads an AEM with Orekit and prints, per record, the elapsed SI seconds from an epoch and the
 * attitude as Orekit holds it (rotation from the external frame to the body, Hipparchus q0..q3,
 * and the spin in body axes, rad/s). Usage: AemCheck DATA_DIR FILE.aem EPOCH TIME_SYSTEM.
 * The CENTER_NAME line is left out: Orekit resolves a centre through JPL ephemerides, which this
 * check does not ship (the centre plays no part in an inertial attitude).
 */
public final class AemCheck {

    private AemCheck() {
    }

    public static void main(final String[] args) throws IOException {
        DataContext.getDefault().getDataProvidersManager().addProvider(new DirectoryCrawler(new File(args[0])));
        final String text = String.join("\n", Files.readAllLines(Path.of(args[1])).stream()
                .filter(line -> !line.startsWith("CENTER_NAME")).toList());
        final Aem aem = new ParserBuilder().buildAemParser()
                .parseMessage(new DataSource(args[1], () -> new StringReader(text)));
        final TimeScale scale = TimeSystemOf.scale(args[3]);
        final AbsoluteDate epoch = new AbsoluteDate(args[2], scale);
        int records = 0;
        for (final AemSegment segment : aem.getSegments()) {
            final AemMetadata m = segment.getMetadata();
            System.out.println(String.format(Locale.ROOT, "# version %.1f type %s frames %s time %s interpolation %s %d",
                    aem.getHeader().getFormatVersion(), m.getAttitudeType(), m.getEndpoints(), m.getTimeSystem(),
                    m.getInterpolationMethod(), m.getInterpolationDegree()));
            final List<TimeStampedAngularCoordinates> data = segment.getData().getAngularCoordinates();
            for (final TimeStampedAngularCoordinates c : data) {
                final Rotation r = c.getRotation();
                final Vector3D w = c.getRotationRate();
                System.out.println(String.format(Locale.ROOT, "%.9f %.17f %.17f %.17f %.17f %.17e %.17e %.17e",
                        c.getDate().durationFrom(epoch), r.getQ0(), r.getQ1(), r.getQ2(), r.getQ3(),
                        w.getX(), w.getY(), w.getZ()));
                records++;
            }
            final TimeStampedAngularCoordinates last = data.get(data.size() - 1);
            final Vector3D y = last.getRotation().applyTo(Vector3D.PLUS_J);
            System.out.println(String.format(Locale.ROOT, "# last record: inertial +Y in body axes = %.15f %.15f %.15f",
                    y.getX(), y.getY(), y.getZ()));
            final AbsoluteDate mid = data.get(0).getDate().shiftedBy(
                    0.5 * last.getDate().durationFrom(data.get(0).getDate()));
            final Rotation r = segment.getAttitudeProvider().getAttitude(
                    (date, frame) -> null, mid, segment.getMetadata().getEndpoints().getExternalFrame().asFrame())
                    .getRotation();
            System.out.println(String.format(Locale.ROOT, "# interpolated at mid-span: %.15f %.15f %.15f %.15f",
                    r.getQ0(), r.getQ1(), r.getQ2(), r.getQ3()));
        }
        System.out.println("# records " + records);
    }

    /** The Orekit time scale of a CCSDS TIME_SYSTEM name (UTC, TAI, GPS, TT). */
    private static final class TimeSystemOf {
        private TimeSystemOf() {
        }

        static TimeScale scale(final String name) {
            final org.orekit.time.TimeScales s = DataContext.getDefault().getTimeScales();
            switch (name) {
                case "UTC": return s.getUTC();
                case "TAI": return s.getTAI();
                case "GPS": return s.getGPS();
                case "TT": return s.getTT();
                default: throw new IllegalArgumentException(name);
            }
        }
    }
}
