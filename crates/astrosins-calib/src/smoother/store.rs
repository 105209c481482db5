//! The smoother's store of instants: blocks of [`BLOCK`] instants, the newest
//! [`MEMORY_BLOCKS`] in memory and the older ones in a temporary file, read back (and written back)
//! one block at a time by the backward pass and by the reading of the rows. The memory of a pass of
//! any length is then bounded (≈ 41 MB of instants), its disk use 640 bytes per instant.
//!
//! The file is created in the system's temporary directory and unlinked at once where the system
//! allows it (Unix): nothing is left behind, even by a killed run; elsewhere it is removed on drop.

use super::rts::Instant;
use super::RunError;
use std::fs::{File, OpenOptions};
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::PathBuf;

/// Instants per block.
pub const BLOCK: usize = 4096;
/// Blocks kept in memory before the oldest go to the temporary file (16 × 4096 × 632 bytes ≈ 41 MB).
pub const MEMORY_BLOCKS: usize = 16;
/// Numbers per instant in the file (little-endian f64).
const F64S: usize = Instant::F64S;
const BLOCK_BYTES: u64 = (BLOCK * F64S * 8) as u64;

#[derive(Debug)]
struct Block {
    items: Vec<Instant>,
    /// Read back from the file (it has a copy there): released after use.
    from_file: bool,
    dirty: bool,
}

#[derive(Debug)]
struct Spill {
    file: File,
    /// Removed on drop when it could not be unlinked at creation.
    path: Option<PathBuf>,
}

impl Drop for Spill {
    fn drop(&mut self) {
        if let Some(p) = &self.path {
            let _ = std::fs::remove_file(p);
        }
    }
}

fn spill_error(e: &std::io::Error) -> RunError {
    RunError::Spill(e.kind())
}

impl Spill {
    fn create() -> Result<Spill, RunError> {
        use std::sync::atomic::{AtomicU64, Ordering};
        static COUNTER: AtomicU64 = AtomicU64::new(0);
        let nanos = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_nanos());
        let name = format!(
            "astrosins-smoother-{}-{nanos}-{}.tmp",
            std::process::id(),
            COUNTER.fetch_add(1, Ordering::Relaxed)
        );
        let path = std::env::temp_dir().join(name);
        let file =
            OpenOptions::new().read(true).write(true).create_new(true).open(&path).map_err(|e| spill_error(&e))?;
        let path = std::fs::remove_file(&path).err().map(|_| path);
        Ok(Spill { file, path })
    }

    fn write(&mut self, b: usize, items: &[Instant]) -> Result<(), RunError> {
        let mut bytes = Vec::with_capacity(items.len() * F64S * 8);
        let mut buf = [0.0; F64S];
        for x in items {
            x.write_f64s(&mut buf);
            bytes.extend(buf.iter().flat_map(|v| v.to_le_bytes()));
        }
        self.file.seek(SeekFrom::Start(b as u64 * BLOCK_BYTES)).map_err(|e| spill_error(&e))?;
        self.file.write_all(&bytes).map_err(|e| spill_error(&e))
    }

    fn read(&mut self, b: usize, n: usize) -> Result<Vec<Instant>, RunError> {
        let mut bytes = vec![0u8; n * F64S * 8];
        self.file.seek(SeekFrom::Start(b as u64 * BLOCK_BYTES)).map_err(|e| spill_error(&e))?;
        self.file.read_exact(&mut bytes).map_err(|e| spill_error(&e))?;
        let mut buf = [0.0; F64S];
        Ok(bytes
            .chunks_exact(F64S * 8)
            .map(|rec| {
                for (v, c) in buf.iter_mut().zip(rec.chunks_exact(8)) {
                    *v = f64::from_le_bytes([c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]]);
                }
                Instant::from_f64s(&buf)
            })
            .collect())
    }
}

/// Blocks of instants, in memory or in the temporary file.
#[derive(Debug)]
pub(super) struct Store {
    blocks: Vec<Option<Block>>,
    len: usize,
    budget: usize,
    resident: usize,
    spill: Option<Spill>,
}

impl Default for Store {
    fn default() -> Self {
        Self::with_memory_blocks(MEMORY_BLOCKS)
    }
}

impl Store {
    /// A store keeping at most `blocks` full blocks in memory (at least 1).
    #[must_use]
    pub(super) fn with_memory_blocks(blocks: usize) -> Self {
        Self { blocks: Vec::new(), len: 0, budget: blocks.max(1), resident: 0, spill: None }
    }

    pub(super) fn len(&self) -> usize {
        self.len
    }

    /// Instants written to the temporary file so far.
    pub(super) fn spilled(&self) -> usize {
        self.blocks.iter().filter(|b| b.is_none()).count() * BLOCK
    }

    fn block_len(&self, b: usize) -> usize {
        BLOCK.min(self.len - b * BLOCK)
    }

    pub(super) fn push(&mut self, x: Instant) -> Result<(), RunError> {
        if self.len % BLOCK == 0 {
            self.blocks.push(Some(Block { items: Vec::with_capacity(BLOCK), from_file: false, dirty: false }));
            self.resident += 1;
            if self.resident > self.budget {
                self.spill_oldest()?;
            }
        }
        if let Some(Some(b)) = self.blocks.last_mut() {
            b.items.push(x);
            self.len += 1;
        }
        Ok(())
    }

    /// The oldest block in memory (never the newest, still filling) goes to the file.
    fn spill_oldest(&mut self) -> Result<(), RunError> {
        let Some(b) = self.blocks.iter().position(Option::is_some) else {
            return Ok(());
        };
        if b + 1 >= self.blocks.len() {
            return Ok(());
        }
        if self.spill.is_none() {
            self.spill = Some(Spill::create()?);
        }
        if let (Some(block), Some(spill)) = (self.blocks[b].take(), self.spill.as_mut()) {
            spill.write(b, &block.items)?;
            self.resident -= 1;
        }
        Ok(())
    }

    fn load(&mut self, b: usize) -> Result<&mut Block, RunError> {
        if self.blocks[b].is_none() {
            let n = self.block_len(b);
            let items = match self.spill.as_mut() {
                Some(s) => s.read(b, n)?,
                None => return Err(RunError::Spill(std::io::ErrorKind::NotFound)),
            };
            self.blocks[b] = Some(Block { items, from_file: true, dirty: false });
        }
        match self.blocks[b].as_mut() {
            Some(block) => Ok(block),
            None => Err(RunError::Spill(std::io::ErrorKind::NotFound)),
        }
    }

    pub(super) fn get(&mut self, k: usize) -> Result<Instant, RunError> {
        Ok(self.load(k / BLOCK)?.items[k % BLOCK])
    }

    pub(super) fn set(&mut self, k: usize, x: Instant) -> Result<(), RunError> {
        let block = self.load(k / BLOCK)?;
        block.items[k % BLOCK] = x;
        block.dirty = true;
        Ok(())
    }

    /// Done with block `b` for now: a block read back from the file is written back if changed and
    /// leaves memory; a block that never left memory stays.
    pub(super) fn release(&mut self, b: usize) -> Result<(), RunError> {
        let Some(Some(block)) = self.blocks.get(b) else {
            return Ok(());
        };
        if !block.from_file {
            return Ok(());
        }
        if let Some(block) = self.blocks[b].take() {
            if block.dirty {
                if let Some(spill) = self.spill.as_mut() {
                    spill.write(b, &block.items)?;
                }
            }
        }
        Ok(())
    }
}
