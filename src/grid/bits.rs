//! Where the surface is: which cubes of a slab are active and which grid
//! vertices their extended neighbourhoods reach, so that RELIABLEGRAD and
//! MERGESHARP work follows the surface instead of the volume (architecture §2,
//! "compute them lazily there").
//!
//! Everything here is a [`BitPlane`]: one bit per vertex (or cube) of a slice,
//! rows of 64-bit words. A slice is classified once ([`BitPlane::set_above`]);
//! a slab's active cubes are a few ANDs, ORs and one-bit shifts of the rows of
//! its two slices ([`BitPlane::set_active_cubes`]); the dilation by the
//! neighbourhood's reach is a handful of word shifts per row
//! ([`BitPlane::set_reach`]). The work is a few word operations per 64 vertices,
//! so the scan of the volume away from the surface runs at memory speed.
//!
//! ```text
//!  slice z   ──set_above──▶ A_z ─┐
//!  slice z+1 ──set_above──▶ A_z+1┴─set_active_cubes──▶ cubes of slab z ──set_reach──▶ vertices reached
//! ```

/// A gradient that gives a plane: finite and not (0,0,0) — what RELIABLEGRAD
/// keeps and every consumer of gradients tests.
#[inline]
pub fn usable_gradient(g: [f32; 3]) -> bool {
    g.iter().all(|c| c.is_finite()) && g.iter().any(|&c| c != 0.0)
}

use usable_gradient as usable;

/// One bit per grid vertex (or cube) of an `nx × ny` slice, x fastest.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct BitPlane {
    nx: usize,
    ny: usize,
    /// 64-bit words per row.
    words: usize,
    bits: Vec<u64>,
}

impl BitPlane {
    /// An all-clear plane of `nx × ny` bits.
    pub fn new(nx: usize, ny: usize) -> Self {
        let words = nx.div_ceil(64).max(1);
        BitPlane {
            nx,
            ny,
            words,
            bits: vec![0; words * ny],
        }
    }

    /// Width and height in bits.
    pub fn dims(&self) -> [usize; 2] {
        [self.nx, self.ny]
    }

    /// The bit of (x, y).
    pub fn get(&self, x: usize, y: usize) -> bool {
        self.bits[y * self.words + x / 64] >> (x % 64) & 1 == 1
    }

    /// True if any bit is set.
    pub fn any(&self) -> bool {
        self.bits.iter().any(|&w| w != 0)
    }

    /// Number of set bits.
    pub fn count(&self) -> u64 {
        self.bits.iter().map(|w| w.count_ones() as u64).sum()
    }

    /// Clears every bit.
    pub fn clear(&mut self) {
        self.bits.fill(0);
    }

    /// The words of row y (bits past `nx` are 0).
    #[inline]
    pub fn row(&self, y: usize) -> &[u64] {
        &self.bits[y * self.words..(y + 1) * self.words]
    }

    /// Sets this plane to `value ≥ iso` for the slice `values` (x fastest).
    /// NaN counts as below, as in the DMC table.
    pub fn set_above(&mut self, values: &[f32], iso: f32) {
        debug_assert_eq!(values.len(), self.nx * self.ny);
        #[cfg(target_arch = "x86_64")]
        if super::simd_available() {
            // SAFETY: the CPU supports AVX2, the one requirement of the function.
            return unsafe { set_above_avx2(self, values, iso) };
        }
        set_above_words(self, values, iso)
    }

    /// Sets this plane to "the gradient is usable" (finite and not (0,0,0)) for
    /// the gradient slice `grads` (x fastest): which vertices give a plane.
    pub fn set_usable(&mut self, grads: &[[f32; 3]]) {
        debug_assert_eq!(grads.len(), self.nx * self.ny);
        for (row, out) in grads
            .chunks_exact(self.nx.max(1))
            .zip(self.bits.chunks_exact_mut(self.words))
        {
            for (chunk, w) in row.chunks(64).zip(out.iter_mut()) {
                let mut word = 0u64;
                for (k, &g) in chunk.iter().enumerate() {
                    word |= u64::from(usable(g)) << k;
                }
                *w = word;
            }
        }
    }

    /// Like [`BitPlane::set_usable`], but only at the vertices set in `mask`
    /// (elsewhere clear): the lazy gradient pass leaves every other gradient
    /// (0,0,0), so only those can be usable.
    pub fn set_usable_masked(&mut self, grads: &[[f32; 3]], mask: &BitPlane) {
        debug_assert_eq!(mask.dims(), self.dims());
        let nx = self.nx;
        for (i, (out, &m)) in self.bits.iter_mut().zip(&mask.bits).enumerate() {
            let (y, x0) = (i / self.words, (i % self.words) * 64);
            let mut word = 0u64;
            let mut bits = m;
            while bits != 0 {
                let k = bits.trailing_zeros() as usize;
                bits &= bits - 1;
                word |= u64::from(usable(grads[x0 + k + nx * y])) << k;
            }
            *out = word;
        }
    }

    /// Bits x0 .. x0 + n (n ≤ 32) of row y as bit 0 .. n of the result; bits
    /// off the plane (x < 0 or x ≥ nx) are 0.
    #[inline]
    pub fn bits(&self, y: usize, x0: i64, n: usize) -> u32 {
        let row = self.row(y);
        let word = |i: i64| -> u64 {
            if i < 0 || i as usize >= row.len() {
                0
            } else {
                row[i as usize]
            }
        };
        let (w, b) = (x0.div_euclid(64), x0.rem_euclid(64) as u32);
        let lo = word(w) >> b;
        let hi = if b > 0 { word(w + 1) << (64 - b) } else { 0 };
        let mask = if n >= 32 { u32::MAX } else { (1u32 << n) - 1 };
        ((lo | hi) as u32) & mask
    }

    /// Sets this plane (of cubes: bit (x, y) = the cube whose lowest corner is
    /// (x, y)) to the active cubes of the slab between the slices classified in
    /// `a` and `b`: some but not all of the 8 corners are above the isovalue.
    /// The last column and row of cubes (no corners beyond them) stay clear.
    pub fn set_active_cubes(&mut self, a: &BitPlane, b: &BitPlane) {
        debug_assert_eq!(a.dims(), self.dims());
        debug_assert_eq!(b.dims(), self.dims());
        self.bits.fill(0);
        let w = self.words;
        for y in 0..self.ny.saturating_sub(1) {
            active_cubes_row(a, b, y, &mut self.bits[y * w..(y + 1) * w]);
        }
    }

    /// Sets this plane (of vertices) to the vertices (x, y) with an active cube
    /// (cx, cy) of `cubes` such that x − cx and y − cy are both in `lo ..= hi`:
    /// the vertices the extended neighbourhoods of those cubes reach in x and y.
    pub fn set_reach(&mut self, cubes: &BitPlane, lo: i64, hi: i64) {
        debug_assert_eq!(cubes.dims(), self.dims());
        self.bits.fill(0);
        let w = self.words;
        let mut dilated = vec![0u64; w];
        let mut scratch = Vec::new();
        let last = self.last_word_mask(self.nx);
        for cy in 0..cubes.ny {
            let src = cubes.row(cy);
            if src.iter().all(|&x| x == 0) {
                continue;
            }
            dilate_row(&mut dilated, src, lo, hi, &mut scratch);
            if let Some(o) = dilated.last_mut() {
                *o &= last;
            }
            let y0 = (cy as i64 + lo).max(0);
            let y1 = (cy as i64 + hi).min(self.ny as i64 - 1);
            for y in y0..=y1 {
                let row = &mut self.bits[y as usize * w..(y as usize + 1) * w];
                for (o, &d) in row.iter_mut().zip(&dilated) {
                    *o |= d;
                }
            }
        }
    }

    /// ORs `other` into this plane.
    pub fn or_with(&mut self, other: &BitPlane) {
        debug_assert_eq!(other.dims(), self.dims());
        for (a, &b) in self.bits.iter_mut().zip(&other.bits) {
            *a |= b;
        }
    }

    /// The plane of `nx × ny` bits whose bit (x, y) is `bits[x + nx·y]`.
    pub fn from_bools(nx: usize, ny: usize, bits: &[bool]) -> Self {
        debug_assert_eq!(bits.len(), nx * ny);
        let mut p = BitPlane::new(nx, ny);
        for (k, _) in bits.iter().enumerate().filter(|(_, &b)| b) {
            let (x, y) = (k % nx.max(1), k / nx.max(1));
            p.bits[y * p.words + x / 64] |= 1 << (x % 64);
        }
        p
    }

    /// Writes the plane as one bool per bit (x fastest) into `out`.
    pub fn to_bools(&self, out: &mut [bool]) {
        debug_assert_eq!(out.len(), self.nx * self.ny);
        out.fill(false);
        for y in 0..self.ny {
            for (i, &word) in self.row(y).iter().enumerate() {
                let mut bits = word;
                while bits != 0 {
                    let x = i * 64 + bits.trailing_zeros() as usize;
                    bits &= bits - 1;
                    out[x + self.nx * y] = true;
                }
            }
        }
    }

    /// The mask of the valid bits of a row's last word when a row holds `n` bits.
    fn last_word_mask(&self, n: usize) -> u64 {
        let used = n.saturating_sub((self.words - 1) * 64);
        match used {
            0 => 0,
            64.. => !0,
            k => (1u64 << k) - 1,
        }
    }
}

/// [`BitPlane::set_above`] compiled with AVX2 (a compare and a mask move per
/// 8 samples).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn set_above_avx2(plane: &mut BitPlane, values: &[f32], iso: f32) {
    set_above_words(plane, values, iso)
}

#[inline(always)]
fn set_above_words(plane: &mut BitPlane, values: &[f32], iso: f32) {
    for (row, out) in values
        .chunks_exact(plane.nx.max(1))
        .zip(plane.bits.chunks_exact_mut(plane.words))
    {
        let chunks = row.chunks_exact(64);
        let rest = chunks.remainder();
        let mut words = out.iter_mut();
        for (chunk, w) in chunks.zip(&mut words) {
            // Eight samples to a byte, so the compiler can use a mask move.
            let mut bytes = [0u8; 8];
            for (b, eight) in bytes.iter_mut().zip(chunk.chunks_exact(8)) {
                let mut m = 0u8;
                for (k, &v) in eight.iter().enumerate() {
                    m |= u8::from(v >= iso) << k;
                }
                *b = m;
            }
            *w = u64::from_le_bytes(bytes);
        }
        if let Some(w) = words.next() {
            let mut word = 0u64;
            for (k, &v) in rest.iter().enumerate() {
                word |= u64::from(v >= iso) << k;
            }
            *w = word;
        }
    }
}

/// Sets `dst` to the OR of `src` shifted by every d in `lo ..= hi` (bits
/// leaving the row dropped, as [`or_shifted`] does). For a range of at most
/// 64 shifts of less than 64 bits each, by doubling on a row padded with one
/// word each side: ⌈log₂ width⌉ shift-ORs instead of one per d.
fn dilate_row(dst: &mut [u64], src: &[u64], lo: i64, hi: i64, scratch: &mut Vec<u64>) {
    dst.fill(0);
    let width = hi - lo + 1;
    if width <= 0 {
        return;
    }
    if width > 64 || lo.abs() > 63 || hi.abs() > 63 {
        for d in lo..=hi {
            or_shifted(dst, src, d);
        }
        return;
    }
    // Padded copy: word 0 and word n + 1 catch what moves off either end.
    let n = src.len();
    scratch.clear();
    scratch.push(0);
    scratch.extend_from_slice(src);
    scratch.push(0);
    // OR of shifts by 0 .. covered (exclusive), doubled until it spans width.
    let mut covered = 1i64;
    while covered < width {
        let step = covered.min(width - covered) as u32;
        // t |= t << step (towards higher bits), across words.
        for i in (0..scratch.len()).rev() {
            let carry = if i > 0 {
                scratch[i - 1] >> (64 - step)
            } else {
                0
            };
            scratch[i] |= (scratch[i] << step) | carry;
        }
        covered += i64::from(step);
    }
    // dst = the padded row shifted by lo, its middle words.
    let (words, bits) = (lo.div_euclid(64), lo.rem_euclid(64) as u32);
    for (i, o) in dst.iter_mut().enumerate().take(n) {
        // dst word i takes padded words i + 1 − words (low) and i − words.
        let j = i as i64 + 1 - words;
        let at = |k: i64| {
            usize::try_from(k)
                .ok()
                .and_then(|k| scratch.get(k))
                .copied()
                .unwrap_or(0)
        };
        let low = at(j);
        let high = if bits > 0 {
            at(j - 1) >> (64 - bits)
        } else {
            0
        };
        *o = (low << bits) | high;
    }
}

/// ORs `src` shifted by `d` bits (bit x goes to x + d; bits leaving the row are
/// dropped) into `dst`.
fn or_shifted(dst: &mut [u64], src: &[u64], d: i64) {
    let n = src.len() as i64;
    let (words, bits) = (d.div_euclid(64), d.rem_euclid(64) as u32);
    for i in 0..n {
        // dst word i takes bits from src words i − words (low part) and i − words − 1.
        let j = i - words;
        let lo = if (0..n).contains(&j) {
            src[j as usize]
        } else {
            0
        };
        let hi = if bits > 0 && (0..n).contains(&(j - 1)) {
            src[(j - 1) as usize] >> (64 - bits)
        } else {
            0
        };
        dst[i as usize] |= (lo << bits) | hi;
    }
}

/// Sets `out` (one row of words of `a`) to the active cubes of cube row y of
/// the slab between the slices classified in `a` and `b`: bit x is the cube
/// whose lowest corner is (x, y), active when some but not all of its 8 corners
/// are above the isovalue. The last column (no corners beyond it) stays clear.
/// False if the row has no active cube.
pub fn active_cubes_row(a: &BitPlane, b: &BitPlane, y: usize, out: &mut [u64]) -> bool {
    let rows = [a.row(y), a.row(y + 1), b.row(y), b.row(y + 1)];
    for (i, o) in out.iter_mut().enumerate() {
        let (mut all, mut any) = (!0u64, 0u64);
        for r in rows {
            let here = r[i];
            let next = (here >> 1) | r.get(i + 1).map_or(0, |n| n << 63);
            all &= here & next;
            any |= here | next;
        }
        *o = any & !all;
    }
    if let Some(o) = out.last_mut() {
        *o &= a.last_word_mask(a.nx.saturating_sub(1));
    }
    out.iter().any(|&w| w != 0)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A small deterministic pseudo-random slice.
    fn slice(nx: usize, ny: usize, seed: u64) -> Vec<f32> {
        let mut s = seed;
        (0..nx * ny)
            .map(|_| {
                s = s
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                if (s >> 60) == 0 {
                    f32::NAN
                } else {
                    ((s >> 33) % 100) as f32
                }
            })
            .collect()
    }

    fn naive_active(a: &[f32], b: &[f32], nx: usize, ny: usize, iso: f32) -> Vec<bool> {
        let mut out = vec![false; nx * ny];
        for y in 0..ny.saturating_sub(1) {
            for x in 0..nx.saturating_sub(1) {
                let i = x + nx * y;
                let c = [i, i + 1, i + nx, i + nx + 1];
                let up: Vec<bool> = c.iter().flat_map(|&k| [a[k] >= iso, b[k] >= iso]).collect();
                out[i] = up.iter().any(|&u| u) && !up.iter().all(|&u| u);
            }
        }
        out
    }

    fn naive_reach(act: &[bool], nx: usize, ny: usize, lo: i64, hi: i64) -> Vec<bool> {
        let mut out = vec![false; nx * ny];
        for cy in 0..ny as i64 {
            for cx in 0..nx as i64 {
                if !act[(cx + nx as i64 * cy) as usize] {
                    continue;
                }
                for y in (cy + lo).max(0)..=(cy + hi).min(ny as i64 - 1) {
                    for x in (cx + lo).max(0)..=(cx + hi).min(nx as i64 - 1) {
                        out[(x + nx as i64 * y) as usize] = true;
                    }
                }
            }
        }
        out
    }

    fn bools(p: &BitPlane) -> Vec<bool> {
        let [nx, ny] = p.dims();
        let mut v = vec![false; nx * ny];
        p.to_bools(&mut v);
        assert_eq!(BitPlane::from_bools(nx, ny, &v).bits, p.bits);
        v
    }

    #[test]
    fn active_cubes_and_reach_match_the_direct_definitions() {
        for (nx, ny) in [(1, 1), (2, 2), (5, 3), (63, 4), (64, 5), (65, 7), (130, 9)] {
            for seed in 0..4 {
                let (mut a, b) = (slice(nx, ny, seed), slice(nx, ny, seed + 100));
                a[(seed as usize * 7) % (nx * ny)] = f32::NAN;
                let iso = 50.0 + seed as f32 * 20.0;
                let (mut pa, mut pb) = (BitPlane::new(nx, ny), BitPlane::new(nx, ny));
                pa.set_above(&a, iso);
                pb.set_above(&b, iso);
                for (k, &v) in a.iter().enumerate() {
                    assert_eq!(pa.get(k % nx, k / nx), v >= iso, "{nx}x{ny} sample {k}");
                }
                let mut plain = BitPlane::new(nx, ny);
                set_above_words(&mut plain, &a, iso);
                assert_eq!(plain.bits, pa.bits);
                let mut cubes = BitPlane::new(nx, ny);
                cubes.set_active_cubes(&pa, &pb);
                let want = naive_active(&a, &b, nx, ny, iso);
                assert_eq!(bools(&cubes), want, "{nx}x{ny} seed {seed}");
                for (lo, hi) in [(-3, 4), (0, 1), (-1, 1), (-70, 70)] {
                    let mut reach = BitPlane::new(nx, ny);
                    reach.set_reach(&cubes, lo, hi);
                    assert_eq!(
                        bools(&reach),
                        naive_reach(&want, nx, ny, lo, hi),
                        "{nx}x{ny} seed {seed} reach {lo}..{hi}"
                    );
                }
            }
        }
    }

    #[test]
    fn dilation_by_doubling_equals_one_shift_per_offset() {
        let mut x = 0x9e37_79b9_u64;
        let mut scratch = Vec::new();
        for words in [1usize, 2, 3, 9] {
            let src: Vec<u64> = (0..words)
                .map(|_| {
                    x ^= x << 13;
                    x ^= x >> 7;
                    x ^= x << 17;
                    x & x.rotate_left(17)
                })
                .collect();
            for (lo, hi) in [
                (-3, 4),
                (0, 0),
                (0, 1),
                (-1, 1),
                (-63, 0),
                (0, 63),
                (-40, 23),
                (5, 9),
                (-9, -5),
                (-70, 70),
                (2, 1),
            ] {
                let mut want = vec![0u64; words];
                for d in lo..=hi {
                    or_shifted(&mut want, &src, d);
                }
                let mut got = vec![u64::MAX; words];
                dilate_row(&mut got, &src, lo, hi, &mut scratch);
                assert_eq!(got, want, "{words} words, {lo}..={hi}");
            }
        }
    }

    #[test]
    fn bit_runs_and_usable_gradients() {
        let (nx, ny) = (130, 3);
        let vals = slice(nx, ny, 9);
        let mut p = BitPlane::new(nx, ny);
        p.set_above(&vals, 50.0);
        for y in 0..ny {
            for x0 in [-40i64, -3, 0, 1, 60, 63, 64, 100, 125, 129, 131] {
                let got = p.bits(y, x0, 8);
                for i in 0..8 {
                    let x = x0 + i;
                    let want = (0..nx as i64).contains(&x) && p.get(x as usize, y);
                    assert_eq!(got >> i & 1 == 1, want, "y {y} x0 {x0} bit {i}");
                }
            }
        }
        let grads: Vec<[f32; 3]> = (0..nx * ny)
            .map(|i| match i % 4 {
                0 => [0.0; 3],
                1 => [f32::NAN, 1.0, 0.0],
                _ => [0.0, 0.0, -(i as f32)],
            })
            .collect();
        let mut u = BitPlane::new(nx, ny);
        u.set_usable(&grads);
        for (i, g) in grads.iter().enumerate() {
            assert_eq!(u.get(i % nx, i / nx), i % 4 >= 2, "{g:?}");
        }
        let mut masked = BitPlane::new(nx, ny);
        masked.set_usable_masked(&grads, &p);
        for (i, g) in grads.iter().enumerate() {
            let want = i % 4 >= 2 && p.get(i % nx, i / nx);
            assert_eq!(masked.get(i % nx, i / nx), want, "{g:?}");
        }
    }

    #[test]
    fn uniform_slices_have_no_active_cubes() {
        let (nx, ny) = (70, 3);
        let mut a = BitPlane::new(nx, ny);
        a.set_above(&vec![1.0; nx * ny], 0.5);
        let mut cubes = BitPlane::new(nx, ny);
        cubes.set_active_cubes(&a, &a);
        assert!(!cubes.any());
        assert_eq!(a.count(), (nx * ny) as u64);
    }

    #[test]
    fn or_with_unites_planes() {
        let mut a = BitPlane::new(100, 2);
        let mut b = BitPlane::new(100, 2);
        a.set_above(&(0..200).map(|i| (i % 3) as f32).collect::<Vec<_>>(), 2.0);
        b.set_above(&(0..200).map(|i| (i % 5) as f32).collect::<Vec<_>>(), 4.0);
        let (ca, cb) = (a.count(), b.count());
        a.or_with(&b);
        assert!(a.count() > ca.max(cb) && a.count() <= ca + cb);
    }
}
