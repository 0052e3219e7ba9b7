//! Conversion between samples on disk (any [`Dtype`], either byte order) and the
//! `f32` values every stage works on.

use super::{Dtype, Endian};

/// The host's byte order: what decoders that hand back samples in memory
/// (TIFF's `read_image_bytes`, `zarrs`) produce, whatever the file's order.
pub const NATIVE_ENDIAN: Endian = if cfg!(target_endian = "big") {
    Endian::Big
} else {
    Endian::Little
};

macro_rules! decode_as {
    ($ty:ty, $n:expr, $bytes:expr, $out:expr, $endian:expr) => {{
        for (o, c) in $out.iter_mut().zip($bytes.chunks_exact($n)) {
            let arr: [u8; $n] = c.try_into().expect("chunk of the sample size");
            let v = match $endian {
                Endian::Little => <$ty>::from_le_bytes(arr),
                Endian::Big => <$ty>::from_be_bytes(arr),
            };
            *o = v as f32;
        }
    }};
}

/// Decodes `out.len()` samples of `dtype` from `bytes` (at least
/// `out.len() × dtype.size()` long) into `f32`.
pub fn decode(bytes: &[u8], dtype: Dtype, endian: Endian, out: &mut [f32]) {
    let n = dtype.size();
    let bytes = &bytes[..out.len() * n];
    match dtype {
        Dtype::U8 => {
            for (o, &b) in out.iter_mut().zip(bytes) {
                *o = b as f32;
            }
        }
        Dtype::I8 => {
            for (o, &b) in out.iter_mut().zip(bytes) {
                *o = b as i8 as f32;
            }
        }
        Dtype::U16 => decode_as!(u16, 2, bytes, out, endian),
        Dtype::I16 => decode_as!(i16, 2, bytes, out, endian),
        Dtype::U32 => decode_as!(u32, 4, bytes, out, endian),
        Dtype::I32 => decode_as!(i32, 4, bytes, out, endian),
        Dtype::F32 => decode_as!(f32, 4, bytes, out, endian),
        Dtype::F64 => decode_as!(f64, 8, bytes, out, endian),
    }
}

macro_rules! encode_as {
    ($ty:ty, $values:expr, $out:expr, $endian:expr, $conv:expr) => {{
        for &v in $values {
            let x: $ty = $conv(v);
            match $endian {
                Endian::Little => $out.extend_from_slice(&x.to_le_bytes()),
                Endian::Big => $out.extend_from_slice(&x.to_be_bytes()),
            }
        }
    }};
}

/// Rounds to the nearest integer and clamps into `[lo, hi]`; NaN becomes `lo`.
fn round_clamp(v: f32, lo: f64, hi: f64) -> f64 {
    let r = (v as f64).round();
    if r.is_nan() {
        lo
    } else {
        r.clamp(lo, hi)
    }
}

/// Appends `values` encoded as `dtype` in byte order `endian` to `out`.
/// Integer types round to nearest and saturate at the type's range.
pub fn encode(values: &[f32], dtype: Dtype, endian: Endian, out: &mut Vec<u8>) {
    let (lo, hi) = dtype.value_range();
    out.reserve(values.len() * dtype.size());
    match dtype {
        Dtype::U8 => encode_as!(u8, values, out, endian, |v| round_clamp(v, lo, hi) as u8),
        Dtype::I8 => encode_as!(i8, values, out, endian, |v| round_clamp(v, lo, hi) as i8),
        Dtype::U16 => encode_as!(u16, values, out, endian, |v| round_clamp(v, lo, hi) as u16),
        Dtype::I16 => encode_as!(i16, values, out, endian, |v| round_clamp(v, lo, hi) as i16),
        Dtype::U32 => encode_as!(u32, values, out, endian, |v| round_clamp(v, lo, hi) as u32),
        Dtype::I32 => encode_as!(i32, values, out, endian, |v| round_clamp(v, lo, hi) as i32),
        Dtype::F32 => encode_as!(f32, values, out, endian, |v| v),
        Dtype::F64 => encode_as!(f64, values, out, endian, |v: f32| v as f64),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_dtype_and_byte_order_round_trips() {
        let values = [0.0f32, 1.0, 7.0, 100.0, 127.0];
        for dtype in Dtype::ALL {
            for endian in [Endian::Little, Endian::Big] {
                let mut bytes = Vec::new();
                encode(&values, dtype, endian, &mut bytes);
                assert_eq!(bytes.len(), values.len() * dtype.size());
                let mut back = [0.0f32; 5];
                decode(&bytes, dtype, endian, &mut back);
                assert_eq!(back, values, "{dtype} {endian:?}");
            }
        }
    }

    #[test]
    fn integers_round_and_saturate() {
        let mut bytes = Vec::new();
        encode(
            &[-5.0, 2.5, 300.0, f32::NAN],
            Dtype::U8,
            Endian::Little,
            &mut bytes,
        );
        assert_eq!(bytes, [0, 3, 255, 0]);
    }

    #[test]
    fn big_endian_is_most_significant_byte_first() {
        let mut bytes = Vec::new();
        encode(&[258.0], Dtype::U16, Endian::Big, &mut bytes);
        assert_eq!(bytes, [1, 2]);
    }
}
