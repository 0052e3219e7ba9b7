//! Writers of the sharp-edge graph (architecture §3), chosen by extension:
//!
//! * `.ply` — binary little endian: `element vertex` (x, y, z, `uchar sharp`,
//!   `uchar degree`) and `element edge` with `int vertex1`, `int vertex2`, the
//!   layout MeshLab reads;
//! * `.obj` — `v x y z` and `l a b` (1-based);
//! * `.vtk` — legacy ASCII POLYDATA: POINTS, LINES, and the degree and class
//!   as point data, so ParaView can colour the corners;
//! * `.vtp` — VTK XML PolyData with the same content, binary in an appended
//!   raw section (UInt64 block headers), as ParaView's reader takes it;
//! * `.line` — the geomview line format that the authors' `findsharp` writes
//!   and `countdegree` reads (`ijkoutColorLINE` / `ijkinLINE` of their IJK
//!   library): `LINEC`, an `r g b a` colour line (red, as `findsharp` writes
//!   sharp edges), `numv nume`, one `x y z` line per vertex, an empty line, and
//!   one `i j` line (0-based) per edge.
//!
//! Only the graph's vertices are written (the mesh's vertices used by sharp
//! edges, re-indexed). Every file goes through [`AtomicFile`]: a failed run
//! leaves nothing.

use super::SharpGraph;
use crate::error::{Error, Result};
use crate::mesh::vtp::{block_header, header, Array, CellKind, IndexType, Section, FOOTER};
use crate::output::AtomicFile;
use std::io::Write;
use std::path::Path;

/// The sharp-edge file extensions [`write_edges`] understands.
pub const EDGE_EXTENSIONS: [&str; 5] = ["ply", "obj", "vtk", "vtp", "line"];

/// A sharp-edge file format.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EdgeFormat {
    /// Binary PLY with `element edge`.
    Ply,
    /// Wavefront OBJ lines.
    Obj,
    /// Legacy VTK POLYDATA.
    Vtk,
    /// VTK XML PolyData.
    Vtp,
    /// Geomview LINE (the authors' tools).
    Line,
}

/// The format `path`'s extension names (case-insensitive); a usage error
/// listing the supported ones otherwise. Call it before long work.
pub fn check_edges_path(path: &Path) -> Result<EdgeFormat> {
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default();
    Ok(match ext.as_str() {
        "ply" => EdgeFormat::Ply,
        "obj" => EdgeFormat::Obj,
        "vtk" => EdgeFormat::Vtk,
        "vtp" => EdgeFormat::Vtp,
        "line" => EdgeFormat::Line,
        _ => {
            return Err(Error::Usage(format!(
                "{}: unknown sharp-edge format '.{ext}'; supported extensions: {}",
                path.display(),
                EDGE_EXTENSIONS.map(|e| format!(".{e}")).join(", ")
            )))
        }
    })
}

/// Writes `graph` to `path` in the format of its extension, atomically.
pub fn write_edges(path: &Path, graph: &SharpGraph) -> Result<()> {
    let format = check_edges_path(path)?;
    let mut f = AtomicFile::create(path)?;
    let degrees = graph.vertex_degrees();
    let r = match format {
        EdgeFormat::Ply => ply(&mut f, graph, &degrees),
        EdgeFormat::Obj => obj(&mut f, graph),
        EdgeFormat::Vtk => vtk(&mut f, graph, &degrees),
        EdgeFormat::Vtp => vtp(&mut f, graph, &degrees),
        EdgeFormat::Line => line(&mut f, graph),
    };
    r.map_err(|e| Error::io(path, e))?;
    f.commit()
}

/// One line describing what the file holds.
fn describe(g: &SharpGraph) -> String {
    format!(
        "sharp edges written by crease {}: {} (dihedral angle < {} deg), {} edges, {} vertices",
        env!("CARGO_PKG_VERSION"),
        if g.selective {
            "SELECTIVEFINDSHARP"
        } else {
            "FINDSHARP"
        },
        g.sharp_angle_deg,
        g.edges.len(),
        g.positions.len()
    )
}

fn ply(f: &mut AtomicFile, g: &SharpGraph, degrees: &[u32]) -> std::io::Result<()> {
    write!(
        f,
        "ply\nformat binary_little_endian 1.0\ncomment {}\nelement vertex {}\n\
         property float x\nproperty float y\nproperty float z\nproperty uchar sharp\n\
         property uchar degree\nelement edge {}\nproperty int vertex1\nproperty int vertex2\n\
         end_header\n",
        describe(g),
        g.positions.len(),
        g.edges.len()
    )?;
    for ((p, &c), &d) in g.positions.iter().zip(&g.classes).zip(degrees) {
        let mut rec = [0u8; 14];
        for (chunk, x) in rec.chunks_exact_mut(4).zip(p) {
            chunk.copy_from_slice(&x.to_le_bytes());
        }
        rec[12] = c;
        rec[13] = d.min(255) as u8;
        f.write_all(&rec)?;
    }
    for e in &g.edges {
        let mut rec = [0u8; 8];
        rec[..4].copy_from_slice(&e[0].to_le_bytes());
        rec[4..].copy_from_slice(&e[1].to_le_bytes());
        f.write_all(&rec)?;
    }
    Ok(())
}

fn obj(f: &mut AtomicFile, g: &SharpGraph) -> std::io::Result<()> {
    writeln!(f, "# {}", describe(g))?;
    for p in &g.positions {
        writeln!(f, "v {} {} {}", p[0], p[1], p[2])?;
    }
    for e in &g.edges {
        writeln!(f, "l {} {}", e[0] as u64 + 1, e[1] as u64 + 1)?;
    }
    Ok(())
}

fn vtk(f: &mut AtomicFile, g: &SharpGraph, degrees: &[u32]) -> std::io::Result<()> {
    let (n, m) = (g.positions.len(), g.edges.len());
    writeln!(
        f,
        "# vtk DataFile Version 3.0\n{}\nASCII\nDATASET POLYDATA",
        describe(g)
    )?;
    writeln!(f, "POINTS {n} float")?;
    for p in &g.positions {
        writeln!(f, "{} {} {}", p[0], p[1], p[2])?;
    }
    writeln!(f, "LINES {m} {}", 3 * m)?;
    for e in &g.edges {
        writeln!(f, "2 {} {}", e[0], e[1])?;
    }
    if n > 0 {
        writeln!(
            f,
            "POINT_DATA {n}\nSCALARS degree int 1\nLOOKUP_TABLE default"
        )?;
        for d in degrees {
            writeln!(f, "{d}")?;
        }
        writeln!(f, "SCALARS sharp int 1\nLOOKUP_TABLE default")?;
        for c in &g.classes {
            writeln!(f, "{c}")?;
        }
    }
    Ok(())
}

/// VTK XML PolyData with `Lines`, binary in an appended raw section (the
/// layout of the mesh `.vtp`, see [`crate::mesh::vtp`]): points, then the
/// `degree` (Int32) and `sharp` (UInt8) point data, then connectivity and offsets.
fn vtp(f: &mut AtomicFile, g: &SharpGraph, degrees: &[u32]) -> std::io::Result<()> {
    let (n, m) = (g.positions.len() as u64, g.edges.len() as u64);
    let index = IndexType::for_max(2 * m);
    let s = index.size();
    let arr = Array::new;
    let arrays = [
        arr(Section::Points, "Float32", "Points", 3, 12 * n),
        arr(Section::PointData, "Int32", "degree", 1, 4 * n),
        arr(Section::PointData, "UInt8", "sharp", 1, n),
        arr(Section::Cells, index.name(), "connectivity", 1, 2 * m * s),
        arr(Section::Cells, index.name(), "offsets", 1, m * s),
    ];
    f.write_all(header(&describe(g), n, CellKind::Lines, m, &arrays).as_bytes())?;
    // AtomicFile is buffered: small writes are cheap.
    f.write_all(&block_header(12 * n))?;
    for p in &g.positions {
        for c in p {
            f.write_all(&c.to_le_bytes())?;
        }
    }
    f.write_all(&block_header(4 * n))?;
    for &d in degrees {
        f.write_all(&d.min(i32::MAX as u32).to_le_bytes())?;
    }
    f.write_all(&block_header(n))?;
    f.write_all(&g.classes)?;
    let mut buf = Vec::with_capacity(16);
    f.write_all(&block_header(2 * m * s))?;
    for e in &g.edges {
        buf.clear();
        index.put(u64::from(e[0]), &mut buf);
        index.put(u64::from(e[1]), &mut buf);
        f.write_all(&buf)?;
    }
    f.write_all(&block_header(m * s))?;
    for k in 1..=m {
        buf.clear();
        index.put(2 * k, &mut buf);
        f.write_all(&buf)?;
    }
    f.write_all(FOOTER.as_bytes())
}

fn line(f: &mut AtomicFile, g: &SharpGraph) -> std::io::Result<()> {
    writeln!(f, "LINEC\n1 0 0 1\n{} {}", g.positions.len(), g.edges.len())?;
    for p in &g.positions {
        writeln!(f, "{} {} {}", p[0], p[1], p[2])?;
    }
    writeln!(f)?;
    for e in &g.edges {
        writeln!(f, "{} {}", e[0], e[1])?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unknown_extensions_are_a_usage_error_naming_the_supported_ones() {
        match check_edges_path(Path::new("out/edges.stl")) {
            Err(Error::Usage(m)) => {
                assert!(m.contains("edges.stl") && m.contains(".line") && m.contains(".vtk"))
            }
            other => panic!("{other:?}"),
        }
        assert_eq!(
            check_edges_path(Path::new("a.LINE")).unwrap(),
            EdgeFormat::Line
        );
    }
}
