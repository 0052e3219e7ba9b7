//! Streaming statistics of a volume: value range, histogram, and the ISO50
//! isovalue (midway between the background and material peaks) that `--iso auto`
//! uses.
//!
//! One pass, constant memory, any input order of slices: the histogram has a
//! fixed number of bins whose width doubles (merging neighbours) whenever a value
//! falls outside the range seen so far, so a stream from stdin needs no first
//! pass to find the range. Integer data start with unit-wide bins, so 8-bit data
//! are counted exactly.

use serde::Serialize;

/// Number of bins of the adaptive histogram (even, so pairs can merge).
const FINE_BINS: usize = 4096;
/// Number of bins of the summary histogram reported and used for peak finding.
pub const SUMMARY_BINS: usize = 256;

/// A histogram over a range that grows by doubling as values arrive.
#[derive(Clone, Debug)]
struct AdaptiveHistogram {
    lo: f64,
    width: f64,
    counts: Vec<u64>,
    started: bool,
}

impl AdaptiveHistogram {
    fn new() -> Self {
        AdaptiveHistogram {
            lo: 0.0,
            width: 1.0,
            counts: vec![0; FINE_BINS],
            started: false,
        }
    }

    fn hi(&self) -> f64 {
        self.lo + self.width * FINE_BINS as f64
    }

    /// Starts the range at the first batch of values.
    fn start(&mut self, min: f64, max: f64, integer: bool) {
        if integer {
            self.lo = min.floor();
            self.width = 1.0;
        } else {
            let span = max - min;
            self.lo = min;
            self.width = if span > 0.0 {
                span / (FINE_BINS as f64 - 1.0)
            } else {
                (min.abs() * 1e-6).max(1e-12)
            };
        }
        self.started = true;
    }

    /// Doubles the bin width, extending the range upwards.
    fn grow_up(&mut self) {
        for k in 0..FINE_BINS / 2 {
            self.counts[k] = self.counts[2 * k] + self.counts[2 * k + 1];
        }
        self.counts[FINE_BINS / 2..].fill(0);
        self.width *= 2.0;
    }

    /// Doubles the bin width, extending the range downwards.
    fn grow_down(&mut self) {
        let half = FINE_BINS / 2;
        for k in (0..half).rev() {
            self.counts[half + k] = self.counts[2 * k] + self.counts[2 * k + 1];
        }
        self.counts[..half].fill(0);
        self.lo -= self.width * FINE_BINS as f64;
        self.width *= 2.0;
    }

    /// Makes sure `[min, max]` fits in the range.
    fn cover(&mut self, min: f64, max: f64) {
        while max >= self.hi() {
            self.grow_up();
        }
        while min < self.lo {
            self.grow_down();
        }
    }

    fn add(&mut self, v: f64) {
        let k = ((v - self.lo) / self.width) as usize;
        self.counts[k.min(FINE_BINS - 1)] += 1;
    }
}

/// Accumulates range, NaN count and histogram over slices of a volume.
#[derive(Clone, Debug)]
pub struct VolumeStats {
    integer: bool,
    min: f64,
    max: f64,
    count: u64,
    nan: u64,
    hist: AdaptiveHistogram,
}

/// A peak of the histogram.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Peak {
    /// Value at the peak (centroid of the counts around it).
    pub value: f64,
    /// Share of all finite samples in the peak's summary bin.
    pub fraction: f64,
}

/// The summary a reader of `crease info` gets.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct StatsSummary {
    /// Smallest finite sample (None if there is none).
    pub min: Option<f64>,
    /// Largest finite sample.
    pub max: Option<f64>,
    /// Number of finite samples.
    pub count: u64,
    /// Number of NaN (and infinite) samples.
    pub nan_count: u64,
    /// Histogram of [`SUMMARY_BINS`] equal bins over `[min, max]`.
    pub histogram: Vec<u64>,
    /// Background (lower) histogram peak, if the histogram has two peaks.
    pub background: Option<Peak>,
    /// Material (higher) histogram peak.
    pub material: Option<Peak>,
    /// ISO50: midway between the background and material peaks.
    pub iso50: Option<f64>,
}

impl VolumeStats {
    /// An empty accumulator; `integer` data get unit-wide starting bins.
    pub fn new(integer: bool) -> Self {
        VolumeStats {
            integer,
            min: f64::INFINITY,
            max: f64::NEG_INFINITY,
            count: 0,
            nan: 0,
            hist: AdaptiveHistogram::new(),
        }
    }

    /// Adds the samples of one slice.
    pub fn add_slice(&mut self, values: &[f32]) {
        let range = finite_range(values);
        let (lo, hi) = (range.min, range.max);
        let finite = values.len() as u64 - range.non_finite;
        self.nan += range.non_finite;
        if finite == 0 {
            return;
        }
        let (lo, hi) = (lo as f64, hi as f64);
        if !self.hist.started {
            self.hist.start(lo, hi, self.integer);
        }
        self.hist.cover(lo, hi);
        self.min = self.min.min(lo);
        self.max = self.max.max(hi);
        self.count += finite;
        for &v in values {
            if v.is_finite() {
                self.hist.add(v as f64);
            }
        }
    }

    /// Range, summary histogram, peaks and ISO50.
    pub fn summary(&self) -> StatsSummary {
        if self.count == 0 {
            return StatsSummary {
                min: None,
                max: None,
                count: 0,
                nan_count: self.nan,
                histogram: vec![],
                background: None,
                material: None,
                iso50: None,
            };
        }
        let coarse = self.coarse_histogram();
        let peaks = two_peaks(&coarse);
        let (background, material, iso50) = match peaks {
            Some((a, b)) => {
                let pa = self.peak(a, &coarse);
                let pb = self.peak(b, &coarse);
                (Some(pa), Some(pb), Some(0.5 * (pa.value + pb.value)))
            }
            None => (None, None, None),
        };
        StatsSummary {
            min: Some(self.min),
            max: Some(self.max),
            count: self.count,
            nan_count: self.nan,
            histogram: coarse,
            background,
            material,
            iso50,
        }
    }

    /// Summary bin holding value `v`.
    fn coarse_bin(&self, v: f64) -> usize {
        let span = self.max - self.min;
        if span <= 0.0 {
            return 0;
        }
        (((v - self.min) / span * SUMMARY_BINS as f64) as usize).min(SUMMARY_BINS - 1)
    }

    /// Value at the centre of fine bin `k`, clamped into the data range.
    fn fine_center(&self, k: usize) -> f64 {
        let c = if self.integer && self.hist.width == 1.0 {
            self.hist.lo + k as f64
        } else {
            self.hist.lo + (k as f64 + 0.5) * self.hist.width
        };
        c.clamp(self.min, self.max)
    }

    fn coarse_histogram(&self) -> Vec<u64> {
        let mut out = vec![0u64; SUMMARY_BINS];
        for (k, &c) in self.hist.counts.iter().enumerate() {
            if c > 0 {
                out[self.coarse_bin(self.fine_center(k))] += c;
            }
        }
        out
    }

    /// Refines summary bin `b` to the centroid of the fine counts in bins b−1..b+1.
    fn peak(&self, b: usize, coarse: &[u64]) -> Peak {
        let (mut sum, mut weight) = (0.0, 0.0);
        for (k, &c) in self.hist.counts.iter().enumerate() {
            if c == 0 {
                continue;
            }
            let v = self.fine_center(k);
            if self.coarse_bin(v).abs_diff(b) <= 1 {
                sum += v * c as f64;
                weight += c as f64;
            }
        }
        Peak {
            value: if weight > 0.0 { sum / weight } else { self.min },
            fraction: coarse[b] as f64 / self.count as f64,
        }
    }
}

/// The background and material peaks of a histogram, lower value first.
///
/// Otsu's threshold splits the histogram into the two classes whose
/// between-class variance is largest (air and material in a CT scan); each
/// peak is the mode of the lightly smoothed histogram (Gaussian, σ = 1 bin) on
/// its side. This is robust to the isolated spikes that exact, noise-free data
/// put in the transition range, where the most prominent local maxima are not
/// the two materials. `None` if one side is empty.
pub(crate) fn two_peaks(hist: &[u64]) -> Option<(usize, usize)> {
    let n = hist.len();
    if n < 3 {
        return None;
    }
    let t = otsu_threshold(hist)?;
    let s = smooth(hist, 1.0);
    let mode = |range: std::ops::Range<usize>| {
        range
            .filter(|&i| hist[i] > 0)
            .max_by(|&a, &b| s[a].total_cmp(&s[b]).then(b.cmp(&a)))
    };
    let lo = mode(0..t + 1)?;
    let hi = mode(t + 1..n)?;
    Some((lo, hi))
}

/// The last bin of the lower class of Otsu's method: the split maximising the
/// between-class variance.
fn otsu_threshold(hist: &[u64]) -> Option<usize> {
    let total: f64 = hist.iter().map(|&c| c as f64).sum();
    if total <= 0.0 {
        return None;
    }
    let sum_all: f64 = hist
        .iter()
        .enumerate()
        .map(|(i, &c)| i as f64 * c as f64)
        .sum();
    let (mut w0, mut sum0) = (0.0, 0.0);
    let mut best: Option<(f64, usize)> = None;
    for (i, &c) in hist.iter().enumerate().take(hist.len() - 1) {
        w0 += c as f64;
        sum0 += i as f64 * c as f64;
        let w1 = total - w0;
        if w0 == 0.0 || w1 == 0.0 {
            continue;
        }
        let d = sum0 / w0 - (sum_all - sum0) / w1;
        let between = w0 * w1 * d * d;
        if best.is_none_or(|(b, _)| between > b) {
            best = Some((between, i));
        }
    }
    best.map(|(_, i)| i)
}

fn smooth(hist: &[u64], sigma: f64) -> Vec<f64> {
    let r = (3.0 * sigma).ceil() as isize;
    let w: Vec<f64> = (-r..=r)
        .map(|d| (-(d * d) as f64 / (2.0 * sigma * sigma)).exp())
        .collect();
    let n = hist.len() as isize;
    (0..n)
        .map(|i| {
            let mut acc = 0.0;
            for d in -r..=r {
                let j = i + d;
                if (0..n).contains(&j) {
                    acc += w[(d + r) as usize] * hist[j as usize] as f64;
                }
            }
            acc
        })
        .collect()
}

/// Reads every slice of `src` and accumulates its statistics.
pub fn scan(src: &mut dyn crate::grid::SliceSource) -> crate::Result<VolumeStats> {
    let info = src.info().clone();
    let mut stats = VolumeStats::new(info.dtype.is_integer());
    let mut slice = vec![0f32; info.grid.slice_len() * info.components];
    for _ in 0..info.grid.dims[2] {
        src.next_slice(&mut slice)?;
        stats.add_slice(&slice);
    }
    Ok(stats)
}

/// The smallest and largest finite values of a slice and how many values are
/// not finite (NaN or ±∞); `min` > `max` (±∞) when none is finite.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FiniteRange {
    /// Smallest finite value (+∞ if none).
    pub min: f32,
    /// Largest finite value (−∞ if none).
    pub max: f32,
    /// Values that are NaN or infinite.
    pub non_finite: u64,
}

/// [`FiniteRange`] of `values`: every slice of every run passes through it
/// (reader thread of `extract`, `info`), so it is written to vectorise (16
/// lanes, branch-free), in an AVX2 build where the CPU has it.
pub fn finite_range(values: &[f32]) -> FiniteRange {
    #[cfg(target_arch = "x86_64")]
    if crate::grid::simd_available() {
        // SAFETY: the CPU supports AVX2, the one requirement of the function.
        return unsafe { finite_range_avx2(values) };
    }
    finite_range_lanes(values)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn finite_range_avx2(values: &[f32]) -> FiniteRange {
    finite_range_lanes(values)
}

#[inline(always)]
fn finite_range_lanes(values: &[f32]) -> FiniteRange {
    const LANES: usize = 16;
    let mut lo = [f32::INFINITY; LANES];
    let mut hi = [f32::NEG_INFINITY; LANES];
    let mut non_finite = 0u64;
    // Blocks short enough that the u32 lane counters cannot overflow.
    for block in values.chunks(LANES << 24) {
        let mut count = [0u32; LANES];
        let chunks = block.chunks_exact(LANES);
        let rest = chunks.remainder();
        for c in chunks {
            for k in 0..LANES {
                let v = c[k];
                let finite = v.abs() < f32::INFINITY;
                count[k] += u32::from(!finite);
                let (l, h) = if finite {
                    (v, v)
                } else {
                    (f32::INFINITY, f32::NEG_INFINITY)
                };
                lo[k] = if l < lo[k] { l } else { lo[k] };
                hi[k] = if h > hi[k] { h } else { hi[k] };
            }
        }
        for &v in rest {
            if v.is_finite() {
                lo[0] = lo[0].min(v);
                hi[0] = hi[0].max(v);
            } else {
                count[0] += 1;
            }
        }
        non_finite += count.iter().map(|&c| u64::from(c)).sum::<u64>();
    }
    FiniteRange {
        min: lo.iter().fold(f32::INFINITY, |a, &b| a.min(b)),
        max: hi.iter().fold(f32::NEG_INFINITY, |a, &b| a.max(b)),
        non_finite,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bimodal(bg: f32, mat: f32, noise: f32) -> VolumeStats {
        let mut st = VolumeStats::new(false);
        let mut x = 1u64;
        let mut rnd = || {
            x = x
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((x >> 33) as f32 / (1u64 << 31) as f32) * 2.0 - 1.0
        };
        for _ in 0..20 {
            let mut slice = Vec::new();
            for i in 0..1000 {
                let base = if i < 700 { bg } else { mat };
                slice.push(base + noise * rnd());
            }
            st.add_slice(&slice);
        }
        st
    }

    #[test]
    fn finite_range_matches_a_plain_loop() {
        let mut x = 12345u64;
        for n in [0usize, 1, 15, 16, 17, 100, 1000] {
            let mut v: Vec<f32> = (0..n)
                .map(|_| {
                    x = x
                        .wrapping_mul(6364136223846793005)
                        .wrapping_add(1442695040888963407);
                    (x >> 40) as f32 - 8e6
                })
                .collect();
            for (k, bad) in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY]
                .iter()
                .enumerate()
            {
                if let Some(s) = v.get_mut(7 * k + 3) {
                    *s = *bad;
                }
            }
            let finite: Vec<f32> = v.iter().copied().filter(|s| s.is_finite()).collect();
            let r = finite_range(&v);
            assert_eq!(r.non_finite, (n - finite.len()) as u64, "n {n}");
            assert_eq!(r.min, finite.iter().copied().fold(f32::INFINITY, f32::min));
            assert_eq!(
                r.max,
                finite.iter().copied().fold(f32::NEG_INFINITY, f32::max)
            );
            assert_eq!(r, finite_range_lanes(&v));
        }
        let none = finite_range(&[f32::NAN; 40]);
        assert!(none.min > none.max && none.non_finite == 40);
    }

    #[test]
    fn iso50_lies_midway_between_background_and_material() {
        let s = bimodal(100.0, 900.0, 20.0).summary();
        let iso = s.iso50.unwrap();
        assert!((iso - 500.0).abs() < 5.0, "iso50 {iso}");
        assert!(s.background.unwrap().fraction > s.material.unwrap().fraction);
    }

    #[test]
    fn growing_the_range_keeps_every_count() {
        let mut st = VolumeStats::new(false);
        st.add_slice(&[1.0, 1.5, 2.0]);
        st.add_slice(&[-1000.0, 5000.0, f32::NAN]);
        let s = st.summary();
        assert_eq!(s.count, 5);
        assert_eq!(s.nan_count, 1);
        assert_eq!(s.histogram.iter().sum::<u64>(), 5);
        assert_eq!((s.min, s.max), (Some(-1000.0), Some(5000.0)));
    }

    #[test]
    fn eight_bit_data_are_counted_exactly() {
        let mut st = VolumeStats::new(true);
        st.add_slice(&[0.0, 255.0, 255.0, 7.0]);
        let s = st.summary();
        assert_eq!(s.histogram[0], 1);
        assert_eq!(s.histogram[255], 2);
        assert_eq!(s.histogram[7], 1);
    }

    #[test]
    fn a_constant_volume_has_no_iso50() {
        let mut st = VolumeStats::new(true);
        st.add_slice(&[5.0; 100]);
        assert_eq!(st.summary().iso50, None);
    }
}
