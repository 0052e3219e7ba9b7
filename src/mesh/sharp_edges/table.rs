//! The edge table of FINDSHARP in bounded memory: half-edges hash-partitioned by
//! their vertex pair, spilled to disk as blocks, then each partition sorted
//! and grouped in RAM.
//!
//! ```text
//!  triangle (a,b,c) ──▶ 3 half-edges {lo, hi, forward?, normal?}
//!        │  partition = splitmix64(lo·2³² + hi ⊕ salt) mod P
//!        ▼
//!  per-partition buffer ──(full, and memory is short)──▶ block appended to    
//!        │                                               one scratch file
//!        ▼  after the last triangle, partition by partition:
//!  blocks + buffer ──▶ 2 Vecs ──sort──▶ merged: groups of equal (lo, hi) = mesh edges
//! ```
//!
//! In memory a half-edge without a normal (the usual case in
//! SELECTIVEFINDSHARP, where only edges between two sharp vertices carry one,
//! and in `crease info`) is one packed u64 whose order is the order of
//! (lo, hi, flags); the few with a normal are kept beside them with it. A
//! partition thus holds three times the half-edges of a 24-byte record in the
//! same memory, and sorts plain integers.
//!
//! All half-edges of one mesh edge land in the same partition, so each
//! partition is processed alone. P is chosen from the expected number of
//! half-edges so that one partition fits the memory budget; a partition that
//! turns out larger (the expectation was low: PLY polygons fan-split into more
//! triangles than faces) is split again with a new salt, up to
//! [`MAX_SPLIT_DEPTH`] times. Groups are handed out in an order that depends on
//! P, so callers must not rely on it (FINDSHARP sorts its result).
//!
//! Block record encoding (little endian): the key `lo·2³² + hi` as a u64 with
//! bit 63 = the face runs lo → hi and bit 31 = a normal follows, then the normal
//! as three f32 when bit 31 is set. Vertex ids are below 2³¹ (PLY `int`), so
//! those bits are free.

use crate::error::{Error, Result};
use crate::mesh::scratch::ScratchFile;
use std::os::unix::fs::FileExt;
use std::path::{Path, PathBuf};

/// The face traverses its edge from the lower to the higher vertex id.
pub(crate) const FLAG_FORWARD: u8 = 1;
/// The half-edge carries a usable face normal (the face is not degenerate and,
/// in SELECTIVEFINDSHARP, both endpoints are sharp).
pub(crate) const FLAG_NORMAL: u8 = 2;

/// Bytes a half-edge without a normal takes in memory (for sizing partitions).
pub(crate) const PLAIN_BYTES: u64 = std::mem::size_of::<u64>() as u64;
/// Bytes a half-edge with a normal takes in memory.
pub(crate) const NORMAL_BYTES: u64 = std::mem::size_of::<NormalEdge>() as u64;
/// How often an oversized partition is split again before it is processed in
/// memory regardless (only a pathological mesh, one edge shared by millions of
/// faces, gets there).
pub(crate) const MAX_SPLIT_DEPTH: u32 = 4;
/// Largest number of records in one spilled block.
const MAX_BLOCK_RECORDS: usize = 8192;
/// Smallest number of records in one spilled block.
const MIN_BLOCK_RECORDS: usize = 256;

const KEY_FORWARD_BIT: u64 = 1 << 63;
const KEY_NORMAL_BIT: u64 = 1 << 31;

/// One side of a mesh edge: the vertex pair, how the face runs along it and the
/// face's unit normal.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct HalfEdge {
    /// `lo · 2³² + hi` with `lo < hi` the two vertex ids.
    pub key: u64,
    /// Unit normal of the face (right-hand rule); meaningful with [`FLAG_NORMAL`].
    pub normal: [f32; 3],
    /// [`FLAG_FORWARD`] | [`FLAG_NORMAL`].
    pub flags: u8,
}

impl HalfEdge {
    /// The two vertex ids, lower first.
    pub fn ends(&self) -> [u32; 2] {
        [(self.key >> 32) as u32, self.key as u32]
    }

    /// The in-memory sort key: lo, hi and the flags packed so that the u64
    /// order is the order of (key, flags).
    fn packed(&self) -> u64 {
        ((self.key >> 32) << 33) | ((self.key & 0x7fff_ffff) << 2) | u64::from(self.flags & 3)
    }

    /// The half-edge of a packed key (without a normal).
    fn unpack(p: u64, normal: [f32; 3]) -> HalfEdge {
        HalfEdge {
            key: ((p >> 33) << 32) | ((p >> 2) & 0x7fff_ffff),
            normal,
            flags: (p & 3) as u8,
        }
    }

    /// Appends the block encoding of this record to `out`.
    fn encode(&self, out: &mut Vec<u8>) {
        let mut key = self.key;
        if self.flags & FLAG_FORWARD != 0 {
            key |= KEY_FORWARD_BIT;
        }
        let has_normal = self.flags & FLAG_NORMAL != 0;
        if has_normal {
            key |= KEY_NORMAL_BIT;
        }
        out.extend_from_slice(&key.to_le_bytes());
        if has_normal {
            for c in self.normal {
                out.extend_from_slice(&c.to_le_bytes());
            }
        }
    }

    /// Decodes one record at the start of `bytes`; returns it and its length.
    fn decode(bytes: &[u8]) -> Option<(HalfEdge, usize)> {
        let raw = u64::from_le_bytes(bytes.get(..8)?.try_into().ok()?);
        let mut flags = 0;
        if raw & KEY_FORWARD_BIT != 0 {
            flags |= FLAG_FORWARD;
        }
        let key = raw & !(KEY_FORWARD_BIT | KEY_NORMAL_BIT);
        if raw & KEY_NORMAL_BIT == 0 {
            return Some((
                HalfEdge {
                    key,
                    normal: [0.0; 3],
                    flags,
                },
                8,
            ));
        }
        let n = bytes.get(8..20)?;
        let f = |k: usize| f32::from_le_bytes([n[k], n[k + 1], n[k + 2], n[k + 3]]);
        Some((
            HalfEdge {
                key,
                normal: [f(0), f(4), f(8)],
                flags: flags | FLAG_NORMAL,
            },
            20,
        ))
    }
}

/// splitmix64: a fast, well-mixing hash of the key (Steele, Lea, Flood 2014).
fn mix(mut x: u64) -> u64 {
    x = x.wrapping_add(0x9e37_79b9_7f4a_7c15);
    x = (x ^ (x >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    x ^ (x >> 31)
}

/// Where one spilled block lies.
#[derive(Clone, Copy, Debug)]
struct BlockRef {
    offset: u64,
    len: u32,
}

/// A half-edge with a normal, in memory: its packed key and the normal.
#[derive(Clone, Copy, Debug)]
struct NormalEdge {
    packed: u64,
    normal: [f32; 3],
}

/// Half-edges in memory: packed keys of those without a normal, and those with.
#[derive(Debug, Default)]
struct Records {
    plain: Vec<u64>,
    normals: Vec<NormalEdge>,
}

impl Records {
    fn push(&mut self, h: HalfEdge) {
        if h.flags & FLAG_NORMAL != 0 {
            self.normals.push(NormalEdge {
                packed: h.packed(),
                normal: h.normal,
            });
        } else {
            self.plain.push(h.packed());
        }
    }

    fn len(&self) -> usize {
        self.plain.len() + self.normals.len()
    }

    fn bytes(&self) -> u64 {
        self.plain.len() as u64 * PLAIN_BYTES + self.normals.len() as u64 * NORMAL_BYTES
    }

    fn is_empty(&self) -> bool {
        self.plain.is_empty() && self.normals.is_empty()
    }

    /// Every record as a [`HalfEdge`] (in no particular order).
    fn iter(&self) -> impl Iterator<Item = HalfEdge> + '_ {
        let plain = self.plain.iter().map(|&p| HalfEdge::unpack(p, [0.0; 3]));
        let normals = self
            .normals
            .iter()
            .map(|n| HalfEdge::unpack(n.packed, n.normal));
        plain.chain(normals)
    }

    /// Sorts, then hands each group of equal vertex pairs to `group`, its
    /// half-edges in (key, flags) order.
    fn group_by_edge(mut self, group: &mut dyn FnMut(&[HalfEdge])) {
        self.plain.sort_unstable();
        self.normals.sort_unstable_by_key(|n| n.packed);
        let (mut i, mut j) = (0, 0);
        let mut g: Vec<HalfEdge> = Vec::with_capacity(4);
        let edge = |p: u64| p >> 2;
        while i < self.plain.len() || j < self.normals.len() {
            let next = match (self.plain.get(i), self.normals.get(j)) {
                (Some(&a), Some(b)) => edge(a).min(edge(b.packed)),
                (Some(&a), None) => edge(a),
                (None, Some(b)) => edge(b.packed),
                (None, None) => break,
            };
            g.clear();
            // Flags without FLAG_NORMAL sort first, so plain records lead.
            while let Some(&a) = self.plain.get(i).filter(|&&a| edge(a) == next) {
                g.push(HalfEdge::unpack(a, [0.0; 3]));
                i += 1;
            }
            while let Some(b) = self.normals.get(j).filter(|b| edge(b.packed) == next) {
                g.push(HalfEdge::unpack(b.packed, b.normal));
                j += 1;
            }
            group(&g);
        }
    }
}

/// One partition: spilled blocks plus the records still in memory.
#[derive(Debug, Default)]
struct Partition {
    blocks: Vec<BlockRef>,
    mem: Records,
    count: u64,
    /// In-memory bytes of all its records (spilled or not).
    bytes: u64,
}

/// The scratch file the blocks go to, created at the first spill.
struct Spill {
    file: ScratchFile,
    end: u64,
    raw: Vec<u8>,
}

/// What the table did, for the report.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub(crate) struct TableStats {
    /// Partitions of the top level.
    pub partitions: u64,
    /// Oversized partitions split again.
    pub splits: u64,
    /// Bytes written to scratch files (all levels).
    pub spilled_bytes: u64,
    /// Half-edges received.
    pub half_edges: u64,
}

/// The half-edge table: push every half-edge, then [`process`](Self::process).
pub(crate) struct HalfEdgeTable {
    salt: u64,
    /// Partitions processed at once.
    threads: usize,
    parts: Vec<Partition>,
    /// Most bytes one partition may take in memory when processed.
    cap: u64,
    /// Bytes of a partition's buffer that make one spilled block.
    block: u64,
    /// Bytes in all in-memory buffers.
    buffered: u64,
    spill: Option<Spill>,
    temp_dir: Option<PathBuf>,
    stats: TableStats,
}

impl HalfEdgeTable {
    /// A table for about `expected_bytes` of half-edges ([`PLAIN_BYTES`] or
    /// [`NORMAL_BYTES`] each) in `budget` bytes of memory, whose partitions
    /// are processed `threads` at a time
    /// ([`HalfEdgeTable::process_parallel`]).
    pub(crate) fn new(
        expected_bytes: u64,
        budget: u64,
        temp_dir: Option<&Path>,
        threads: usize,
    ) -> Self {
        Self::with_salt(expected_bytes, budget, temp_dir, 0, threads)
    }

    fn with_salt(
        expected: u64,
        budget: u64,
        temp_dir: Option<&Path>,
        salt: u64,
        threads: usize,
    ) -> Self {
        // T partitions of `cap` bytes are resident while being sorted, next to
        // at most cap/2 + P·block buffered bytes of the others: ≈ (T + ½)·cap.
        let threads = threads.max(1);
        let cap = (budget * 2 / (2 * threads as u64 + 1)).max(64 * NORMAL_BYTES);
        let p = usize::try_from(expected.div_ceil(cap).max(1)).unwrap_or(usize::MAX);
        let block = (cap / (2 * p as u64)).clamp(
            MIN_BLOCK_RECORDS as u64 * PLAIN_BYTES,
            MAX_BLOCK_RECORDS as u64 * PLAIN_BYTES,
        );
        HalfEdgeTable {
            salt,
            threads,
            parts: (0..p).map(|_| Partition::default()).collect(),
            cap,
            block,
            buffered: 0,
            spill: None,
            temp_dir: temp_dir.map(Path::to_path_buf),
            stats: TableStats {
                partitions: p as u64,
                ..TableStats::default()
            },
        }
    }

    /// Adds one half-edge.
    pub(crate) fn push(&mut self, h: HalfEdge) -> Result<()> {
        let p = (mix(h.key ^ self.salt) % self.parts.len() as u64) as usize;
        let size = if h.flags & FLAG_NORMAL != 0 {
            NORMAL_BYTES
        } else {
            PLAIN_BYTES
        };
        // The buffers of the other partitions wait in memory while one is
        // processed, so they may hold cap/2; a lone partition may hold cap.
        let spill_above = if self.parts.len() == 1 {
            self.cap
        } else {
            self.cap / 2
        };
        let part = &mut self.parts[p];
        part.mem.push(h);
        part.count += 1;
        part.bytes += size;
        self.buffered += size;
        self.stats.half_edges += 1;
        if part.mem.bytes() >= self.block && self.buffered > spill_above {
            self.flush(p)?;
        }
        if self.buffered > self.cap {
            for q in 0..self.parts.len() {
                self.flush(q)?;
            }
        }
        Ok(())
    }

    /// Writes partition `p`'s buffer as one block. Blocks are not compressed:
    /// the pushes that spill are FINDSHARP's serial step, and zstd there
    /// (level 1) was a third of its time for half the bytes.
    fn flush(&mut self, p: usize) -> Result<()> {
        if self.parts[p].mem.is_empty() {
            return Ok(());
        }
        if self.spill.is_none() {
            let file = ScratchFile::create(self.temp_dir.as_deref(), "edge-table")?;
            self.spill = Some(Spill {
                file,
                end: 0,
                raw: Vec::new(),
            });
        }
        let spill = self
            .spill
            .as_mut()
            .ok_or_else(|| internal("no spill file"))?;
        let part = &mut self.parts[p];
        spill.raw.clear();
        for h in part.mem.iter() {
            h.encode(&mut spill.raw);
        }
        let data = &spill.raw;
        spill
            .file
            .file()
            .write_all_at(data, spill.end)
            .map_err(|e| Error::io(spill.file.path(), e))?;
        let too_big = |_| internal("spilled block larger than 4 GiB");
        part.blocks.push(BlockRef {
            offset: spill.end,
            len: u32::try_from(data.len()).map_err(too_big)?,
        });
        spill.end += data.len() as u64;
        self.stats.spilled_bytes += data.len() as u64;
        self.buffered -= part.mem.bytes();
        part.mem = Records::default();
        Ok(())
    }

    /// Hands every group of half-edges with the same vertex pair to `group`,
    /// partition by partition (each group exactly once; order unspecified).
    pub(crate) fn process(mut self, group: &mut dyn FnMut(&[HalfEdge])) -> Result<TableStats> {
        self.process_level(0, group)?;
        Ok(self.stats)
    }

    /// [`HalfEdgeTable::process`] with the partitions spread over the
    /// `threads` the table was made for: `init` makes one accumulator per
    /// partition, `group` adds a group to it; the accumulators come back in
    /// partition order, so what the caller merges from them in that order
    /// does not depend on the thread count.
    pub(crate) fn process_parallel<R: Send>(
        mut self,
        init: impl Fn() -> R + Sync,
        group: impl Fn(&mut R, &[HalfEdge]) + Sync,
    ) -> Result<(Vec<R>, TableStats)> {
        let parts = std::mem::take(&mut self.parts);
        let threads = self.threads.clamp(1, parts.len().max(1));
        let mut shares: Vec<Vec<(usize, Partition)>> = (0..threads).map(|_| Vec::new()).collect();
        for (i, part) in parts.into_iter().enumerate() {
            shares[i % threads].push((i, part));
        }
        let this = &self.processor();
        let (init, group) = (&init, &group);
        let run = move |share: Vec<(usize, Partition)>| -> Result<Vec<(usize, R, TableStats)>> {
            share
                .into_iter()
                .map(|(i, part)| {
                    let mut acc = init();
                    let st = this.partition(part, 0, &mut |g| group(&mut acc, g))?;
                    Ok((i, acc, st))
                })
                .collect()
        };
        let done = crate::workers::run_parts(shares, run);
        let mut out: Vec<(usize, R, TableStats)> = Vec::new();
        for d in done {
            out.extend(d?);
        }
        out.sort_by_key(|(i, ..)| *i);
        let mut stats = self.stats;
        let accs = out
            .into_iter()
            .map(|(_, acc, st)| {
                stats.add_splits(&st);
                acc
            })
            .collect();
        Ok((accs, stats))
    }

    fn process_level(&mut self, depth: u32, group: &mut dyn FnMut(&[HalfEdge])) -> Result<()> {
        let parts = std::mem::take(&mut self.parts);
        self.buffered = 0;
        let this = self.processor();
        let mut stats = TableStats::default();
        for part in parts {
            stats.add_splits(&this.partition(part, depth, group)?);
        }
        self.stats.add_splits(&stats);
        Ok(())
    }

    /// What processing a partition reads: shareable between threads (the
    /// spill file is read with positioned reads).
    fn processor(&self) -> Processor<'_> {
        Processor {
            spill: self.spill.as_ref().map(|s| &s.file),
            cap: self.cap,
            salt: self.salt,
            temp_dir: self.temp_dir.as_deref(),
        }
    }
}

/// The read-only part of a [`HalfEdgeTable`] that processes its partitions.
struct Processor<'a> {
    spill: Option<&'a ScratchFile>,
    cap: u64,
    salt: u64,
    temp_dir: Option<&'a Path>,
}

impl TableStats {
    /// Adds the split counts and spilled bytes of a partition's processing.
    fn add_splits(&mut self, other: &TableStats) {
        self.splits += other.splits;
        self.spilled_bytes += other.spilled_bytes;
    }
}

impl Processor<'_> {
    /// Groups one partition (split again first if oversized); returns the
    /// splits and spilled bytes that took.
    fn partition(
        &self,
        part: Partition,
        depth: u32,
        group: &mut dyn FnMut(&[HalfEdge]),
    ) -> Result<TableStats> {
        if part.bytes > self.cap && depth < MAX_SPLIT_DEPTH {
            return self.split(part, depth, group);
        }
        self.load(part)?.group_by_edge(group);
        Ok(TableStats::default())
    }

    /// Re-partitions an oversized partition with a new salt and processes it.
    fn split(
        &self,
        part: Partition,
        depth: u32,
        group: &mut dyn FnMut(&[HalfEdge]),
    ) -> Result<TableStats> {
        let budget = self.cap * 3 / 2;
        let salt = mix(self.salt ^ (0x5eed + u64::from(depth)));
        // Twice the partitions the size asks for: the split must leave room.
        let mut sub =
            HalfEdgeTable::with_salt(part.bytes.saturating_mul(2), budget, self.temp_dir, salt, 1);
        for b in &part.blocks {
            for h in self.read_block(b)? {
                sub.push(h)?;
            }
        }
        for h in part.mem.iter() {
            sub.push(h)?;
        }
        sub.process_level(depth + 1, group)?;
        Ok(TableStats {
            splits: 1 + sub.stats.splits,
            spilled_bytes: sub.stats.spilled_bytes,
            ..TableStats::default()
        })
    }

    /// All records of a partition in memory.
    fn load(&self, part: Partition) -> Result<Records> {
        let mut records = part.mem;
        let more = (part.count as usize).saturating_sub(records.len());
        records.plain.try_reserve(more).map_err(|_| {
            Error::Other(format!(
                "cannot hold {} mesh half-edges in memory; give FINDSHARP a larger memory budget",
                part.count
            ))
        })?;
        for b in &part.blocks {
            for h in self.read_block(b)? {
                records.push(h);
            }
        }
        Ok(records)
    }

    /// Reads and decodes one spilled block.
    fn read_block(&self, b: &BlockRef) -> Result<Vec<HalfEdge>> {
        let spill = self
            .spill
            .ok_or_else(|| internal("block without spill file"))?;
        let path = spill.path();
        let mut raw = vec![0u8; b.len as usize];
        spill
            .file()
            .read_exact_at(&mut raw, b.offset)
            .map_err(|e| Error::io(path, e))?;
        let mut out = Vec::with_capacity(raw.len() / 8);
        let mut at = 0;
        while at < raw.len() {
            let (h, n) = HalfEdge::decode(&raw[at..]).ok_or_else(|| {
                Error::Other(format!("{}: damaged edge-table block", path.display()))
            })?;
            out.push(h);
            at += n;
        }
        Ok(out)
    }
}

fn internal(what: &str) -> Error {
    Error::Other(format!(
        "internal error in the FINDSHARP edge table: {what}"
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn half(lo: u32, hi: u32, k: u32) -> HalfEdge {
        HalfEdge {
            key: (u64::from(lo) << 32) | u64::from(hi),
            normal: [k as f32, 0.5, -1.0],
            flags: if k.is_multiple_of(3) { FLAG_NORMAL } else { 0 } | (k % 2) as u8,
        }
    }

    /// Every (lo, hi) with lo < hi < n, each twice.
    fn fill(table: &mut HalfEdgeTable, n: u32) -> Vec<HalfEdge> {
        let mut all = Vec::new();
        let mut k = 0;
        for lo in 0..n {
            for hi in lo + 1..n {
                for _ in 0..2 {
                    let mut h = half(lo, hi, k);
                    if h.flags & FLAG_NORMAL == 0 {
                        h.normal = [0.0; 3];
                    }
                    table.push(h).unwrap();
                    all.push(h);
                    k += 1;
                }
            }
        }
        all
    }

    fn collect(table: HalfEdgeTable) -> (Vec<Vec<HalfEdge>>, TableStats) {
        let mut groups = Vec::new();
        let stats = table.process(&mut |g| groups.push(g.to_vec())).unwrap();
        groups.sort_by_key(|g| g[0].key);
        (groups, stats)
    }

    #[test]
    fn partitions_on_threads_give_the_groups_of_one_thread() {
        for budget in [1 << 30, 6_000] {
            let mut one = HalfEdgeTable::new(100, budget, None, 1);
            let mut three = HalfEdgeTable::new(100, budget, None, 3);
            fill(&mut one, 50);
            fill(&mut three, 50);
            let (g_one, s_one) = collect(one);
            let (accs, s_three) = three
                .process_parallel(Vec::new, |acc: &mut Vec<Vec<HalfEdge>>, g| {
                    acc.push(g.to_vec())
                })
                .unwrap();
            let mut g_three = accs.concat();
            g_three.sort_by_key(|g| g[0].key);
            assert_eq!(g_three, g_one, "budget {budget}");
            assert_eq!(s_three.half_edges, s_one.half_edges);
            assert_eq!(accs.len() as u64, s_three.partitions);
            if budget < 1 << 20 {
                assert!(
                    s_three.splits > 0 && s_three.spilled_bytes > 0,
                    "{s_three:?}"
                );
            }
        }
    }

    #[test]
    fn encoding_round_trips() {
        for k in 0..6 {
            let mut h = half(7, (1 << 31) - 1, k);
            if h.flags & FLAG_NORMAL == 0 {
                h.normal = [0.0; 3];
            }
            let mut buf = Vec::new();
            h.encode(&mut buf);
            let (back, n) = HalfEdge::decode(&buf).unwrap();
            assert_eq!(n, buf.len());
            assert_eq!(back, h);
            assert_eq!(back.ends(), [7, (1 << 31) - 1]);
        }
        assert!(HalfEdge::decode(&[1, 2, 3]).is_none());
    }

    #[test]
    fn tiny_budget_spills_and_splits_but_groups_are_the_same() {
        let mut big = HalfEdgeTable::new(10_000, 1 << 30, None, 1);
        let mut small = HalfEdgeTable::new(100, 2_000, None, 1);
        let all = fill(&mut big, 60);
        fill(&mut small, 60);
        let (g_big, s_big) = collect(big);
        let (g_small, s_small) = collect(small);
        assert_eq!(s_big.partitions, 1);
        assert_eq!(s_big.spilled_bytes, 0);
        assert!(s_small.spilled_bytes > 0, "{s_small:?}");
        assert!(s_small.splits > 0, "{s_small:?}");
        assert_eq!(g_big.len(), 60 * 59 / 2);
        assert_eq!(g_big, g_small);
        assert!(g_big.iter().all(|g| g.len() == 2 && g[0].key == g[1].key));
        assert_eq!(s_small.half_edges, all.len() as u64);
        // Each group is what was pushed for its pair (normals kept), in
        // (key, flags) order.
        let mut want = all.clone();
        want.sort_by_key(|h| (h.key, h.flags));
        assert_eq!(g_big.concat(), want);
    }
}
