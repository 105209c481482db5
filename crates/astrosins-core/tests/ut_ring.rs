//! The ring buffer every streaming stage uses: a full queue drops its oldest element and counts it,
//! a sliding window evicts without counting, absolute indices survive wrap-around.

use astrosins_core::ring::Ring;

#[test]
fn a_full_queue_drops_the_oldest_and_counts_it() {
    let mut r: Ring<u32, 4> = Ring::new();
    for x in 0..4 {
        assert_eq!(r.push(x), None);
    }
    assert!(r.is_full());
    assert_eq!(r.push(4), Some(0));
    assert_eq!(r.push(5), Some(1));
    assert_eq!(r.dropped(), 2);
    assert_eq!(r.iter().copied().collect::<Vec<_>>(), vec![2, 3, 4, 5]);
    assert_eq!(r.pop(), Some(2));
    assert_eq!(r.len(), 3);
}

#[test]
fn a_sliding_window_evicts_without_counting_and_keeps_absolute_indices() {
    let mut r: Ring<u64, 8> = Ring::with_capacity(3);
    assert_eq!(r.capacity(), 3);
    for x in 0..10u64 {
        r.slide(100 + x);
    }
    assert_eq!(r.dropped(), 0);
    assert_eq!(r.pushed(), 10);
    // Samples 7, 8, 9 are held; 6 is gone.
    assert_eq!(r.get_abs(6), None);
    assert_eq!(r.get_abs(7), Some(&107));
    assert_eq!(r.get_abs(9), Some(&109));
    assert_eq!(r.get_abs(10), None);
    assert_eq!(r.front(), Some(&107));
}

#[test]
fn retain_keeps_order_and_restart_resets_the_index_not_the_drops() {
    let mut r: Ring<i32, 5> = Ring::new();
    for x in [1, -2, 3, -4, 5, 6] {
        let _ = r.push(x);
    }
    assert_eq!(r.dropped(), 1);
    assert_eq!(r.retain(|x| *x > 0), 2);
    assert_eq!(r.iter().copied().collect::<Vec<_>>(), vec![3, 5, 6]);
    r.restart();
    assert!(r.is_empty());
    assert_eq!(r.pushed(), 0);
    assert_eq!(r.dropped(), 1);
    assert_eq!(Ring::<i32, 5>::with_capacity(0).capacity(), 1);
    assert_eq!(Ring::<i32, 5>::with_capacity(9).capacity(), 5);
}
