//! Writes DICOM Part 10 slice files for the tests (dicom-object's writer;
//! RLE Lossless by a hand-made PackBits encoder).

use dicom_core::value::{PixelFragmentSequence, Value};
use dicom_core::{DataElement, PrimitiveValue, VR};
use dicom_dictionary_std::{tags, uids};
use dicom_object::{FileMetaTableBuilder, InMemDicomObject};
use std::path::Path;

/// One image to write.
#[derive(Clone, Debug)]
pub struct Img {
    pub series: String,
    pub instance: i64,
    pub position: Option<[f64; 3]>,
    pub orientation: [f64; 6],
    /// Pixel Spacing: row spacing (y), column spacing (x).
    pub pixel_spacing: [f64; 2],
    pub thickness: Option<f64>,
    pub cols: usize,
    pub rows: usize,
    pub bits_allocated: u16,
    pub bits_stored: u16,
    pub signed: bool,
    pub slope: f64,
    pub intercept: f64,
    /// Stored values, x fastest.
    pub stored: Vec<i64>,
    pub samples_per_pixel: u16,
    pub rle: bool,
}

impl Img {
    /// A 16-bit unsigned axial image of `cols` × `rows` at z = `z`.
    pub fn axial(series: &str, cols: usize, rows: usize, z: f64, stored: Vec<i64>) -> Img {
        Img {
            series: series.into(),
            instance: 1,
            position: Some([-10.0, 20.0, z]),
            orientation: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0],
            pixel_spacing: [1.0, 1.0],
            thickness: None,
            cols,
            rows,
            bits_allocated: 16,
            bits_stored: 16,
            signed: false,
            slope: 1.0,
            intercept: 0.0,
            stored,
            samples_per_pixel: 1,
            rle: false,
        }
    }
}

/// A decimal string (DS) of several values.
fn ds(v: &[f64]) -> String {
    v.iter()
        .map(|x| format!("{x}"))
        .collect::<Vec<_>>()
        .join("\\")
}

/// The stored values as little-endian samples of `bits_allocated` bits.
fn sample_bytes(img: &Img) -> Vec<u8> {
    let mut out = Vec::new();
    for &v in &img.stored {
        match img.bits_allocated {
            8 => out.push(v as u8),
            16 => out.extend_from_slice(&(v as u16).to_le_bytes()),
            _ => out.extend_from_slice(&(v as u32).to_le_bytes()),
        }
    }
    out
}

/// RLE Lossless (PS3.5 Annex G) of one frame: one segment per byte plane,
/// most significant first, each PackBits with literal runs only.
fn rle_frame(img: &Img) -> Vec<u8> {
    let bytes = (img.bits_allocated / 8) as usize;
    let raw = sample_bytes(img);
    let mut segments = Vec::new();
    for plane in (0..bytes).rev() {
        let plane: Vec<u8> = raw.chunks(bytes).map(|c| c[plane]).collect();
        let mut seg = Vec::new();
        for run in plane.chunks(128) {
            seg.push((run.len() - 1) as u8);
            seg.extend_from_slice(run);
        }
        if seg.len() % 2 == 1 {
            seg.push(0);
        }
        segments.push(seg);
    }
    let mut header = [0u32; 16];
    header[0] = segments.len() as u32;
    let mut offset = 64u32;
    for (i, s) in segments.iter().enumerate() {
        header[i + 1] = offset;
        offset += s.len() as u32;
    }
    let mut out: Vec<u8> = header.iter().flat_map(|v| v.to_le_bytes()).collect();
    for s in segments {
        out.extend(s);
    }
    out
}

/// Writes `img` as a DICOM Part 10 file.
pub fn write_img(path: &Path, img: &Img) {
    let sop = format!("{}.{}", img.series, img.instance + 1000);
    let mut obj = InMemDicomObject::from_element_iter([
        DataElement::new(tags::SOP_CLASS_UID, VR::UI, uids::CT_IMAGE_STORAGE),
        DataElement::new(tags::SOP_INSTANCE_UID, VR::UI, sop.as_str()),
        DataElement::new(tags::MODALITY, VR::CS, "CT"),
        DataElement::new(tags::SERIES_DESCRIPTION, VR::LO, "test scan"),
        DataElement::new(tags::SERIES_INSTANCE_UID, VR::UI, img.series.as_str()),
        DataElement::new(tags::SERIES_NUMBER, VR::IS, "3"),
        DataElement::new(
            tags::INSTANCE_NUMBER,
            VR::IS,
            img.instance.to_string().as_str(),
        ),
        DataElement::new(
            tags::IMAGE_ORIENTATION_PATIENT,
            VR::DS,
            ds(&img.orientation).as_str(),
        ),
        DataElement::new(
            tags::SAMPLES_PER_PIXEL,
            VR::US,
            PrimitiveValue::from(img.samples_per_pixel),
        ),
        DataElement::new(
            tags::PHOTOMETRIC_INTERPRETATION,
            VR::CS,
            if img.samples_per_pixel == 1 {
                "MONOCHROME2"
            } else {
                "RGB"
            },
        ),
        DataElement::new(tags::ROWS, VR::US, PrimitiveValue::from(img.rows as u16)),
        DataElement::new(tags::COLUMNS, VR::US, PrimitiveValue::from(img.cols as u16)),
        DataElement::new(tags::PIXEL_SPACING, VR::DS, ds(&img.pixel_spacing).as_str()),
        DataElement::new(
            tags::BITS_ALLOCATED,
            VR::US,
            PrimitiveValue::from(img.bits_allocated),
        ),
        DataElement::new(
            tags::BITS_STORED,
            VR::US,
            PrimitiveValue::from(img.bits_stored),
        ),
        DataElement::new(
            tags::HIGH_BIT,
            VR::US,
            PrimitiveValue::from(img.bits_stored - 1),
        ),
        DataElement::new(
            tags::PIXEL_REPRESENTATION,
            VR::US,
            PrimitiveValue::from(img.signed as u16),
        ),
        DataElement::new(tags::RESCALE_SLOPE, VR::DS, ds(&[img.slope]).as_str()),
        DataElement::new(
            tags::RESCALE_INTERCEPT,
            VR::DS,
            ds(&[img.intercept]).as_str(),
        ),
    ]);
    if let Some(p) = img.position {
        obj.put(DataElement::new(
            tags::IMAGE_POSITION_PATIENT,
            VR::DS,
            ds(&p).as_str(),
        ));
    }
    if let Some(t) = img.thickness {
        obj.put(DataElement::new(
            tags::SLICE_THICKNESS,
            VR::DS,
            ds(&[t]).as_str(),
        ));
    }
    if img.samples_per_pixel != 1 {
        obj.put(DataElement::new(
            tags::PLANAR_CONFIGURATION,
            VR::US,
            PrimitiveValue::from(0u16),
        ));
    }
    let vr = if img.bits_allocated == 8 {
        VR::OB
    } else {
        VR::OW
    };
    let ts = if img.rle {
        obj.put(DataElement::new(
            tags::PIXEL_DATA,
            VR::OB,
            Value::from(PixelFragmentSequence::new(vec![], vec![rle_frame(img)])),
        ));
        uids::RLE_LOSSLESS
    } else {
        obj.put(DataElement::new(
            tags::PIXEL_DATA,
            vr,
            PrimitiveValue::from(sample_bytes(img)),
        ));
        uids::EXPLICIT_VR_LITTLE_ENDIAN
    };
    let file = obj
        .with_meta(FileMetaTableBuilder::new().transfer_syntax(ts))
        .expect("meta table");
    file.write_to_file(path).expect("DICOM file written");
}
