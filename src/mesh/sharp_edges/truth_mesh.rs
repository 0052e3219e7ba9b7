//! A triangle mesh as ground truth (`--truth PART.obj|.ply|.stl`, a CAD part):
//! read whole (a truth mesh is small), exact duplicate positions welded (STL
//! stores every triangle's corners), moved into τ space (x/sx, y/sy, z/sz
//! after the origin) and indexed in a uniform grid of cells, so that the
//! distance from a point to the nearest triangle and that triangle's outward
//! normal are found by searching rings of cells outward until no nearer
//! triangle can remain. τ is affine, so distances measured in τ space are the
//! exact per-axis voxel distances.
//!
//! Outward: the mesh's faces are taken as oriented by the right-hand rule; if
//! its signed volume is negative (inward-facing), every normal is reversed
//! ([`TruthMesh::reversed`] says so).

use super::frame::VoxelFrame;
use crate::error::{Error, Result};
pub(crate) use crate::geom::{cross, dot, norm as len, point_triangle_distance, sub};
use crate::mesh::PlyReader;
use std::collections::HashMap;
use std::io::{BufRead, BufReader, Read};
use std::path::Path;

/// Positions and triangles as read, before welding.
type Soup = (Vec<[f64; 3]>, Vec<[u32; 3]>);

/// Edge of a grid cell, in voxels (τ units).
const CELL_VOXELS: f64 = 2.0;
/// Most grid cells a truth mesh may be indexed in.
const MAX_CELLS: usize = 1 << 24;

/// A truth mesh in world units, as read (positions welded).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MeshData {
    /// Vertex positions (world).
    pub vertices: Vec<[f64; 3]>,
    /// Triangles (vertex indices).
    pub triangles: Vec<[u32; 3]>,
}

impl MeshData {
    /// Reads `.obj`, `.ply` or `.stl` (by extension), welding exact duplicate
    /// positions and dropping triangles with a repeated vertex.
    pub fn read(path: &Path) -> Result<Self> {
        let name = path.display().to_string();
        let ext = path
            .extension()
            .map(|e| e.to_string_lossy().to_ascii_lowercase())
            .unwrap_or_default();
        let (vertices, triangles) = match ext.as_str() {
            "obj" => {
                let f = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
                read_obj(BufReader::new(f), &name)?
            }
            "ply" => read_ply(path)?,
            "stl" => {
                let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
                read_stl(&bytes, &name)?
            }
            _ => {
                return Err(Error::input(
                    &name,
                    "a truth mesh must be .obj, .ply or .stl",
                ))
            }
        };
        if triangles.is_empty() {
            return Err(Error::input(&name, "the truth mesh has no triangles"));
        }
        Ok(weld(vertices, triangles))
    }
}

/// Merges vertices at bit-identical positions; drops triangles left with a
/// repeated vertex.
fn weld(vertices: Vec<[f64; 3]>, triangles: Vec<[u32; 3]>) -> MeshData {
    let mut seen: HashMap<[u64; 3], u32> = HashMap::new();
    let mut map = Vec::with_capacity(vertices.len());
    let mut out = Vec::new();
    for v in &vertices {
        // +0.0 and −0.0 are one point.
        let key = v.map(|c| (c + 0.0).to_bits());
        let id = *seen.entry(key).or_insert_with(|| {
            out.push(*v);
            out.len() as u32 - 1
        });
        map.push(id);
    }
    let triangles = triangles
        .into_iter()
        .map(|t| t.map(|i| map[i as usize]))
        .filter(|t| t[0] != t[1] && t[1] != t[2] && t[0] != t[2])
        .collect();
    MeshData {
        vertices: out,
        triangles,
    }
}

/// Reads Wavefront OBJ: `v x y z` and `f` (polygons fan-split; `i`, `i/t`,
/// `i//n`, `i/t/n`; negative indices count back from the last vertex read);
/// every other line is ignored.
pub fn read_obj<R: BufRead>(r: R, name: &str) -> Result<Soup> {
    let mut vertices = Vec::new();
    let mut triangles = Vec::new();
    for (no, line) in r.lines().enumerate() {
        let line = line.map_err(|e| Error::input(name, format!("cannot read: {e}")))?;
        let at = |what: String| Error::input(name, format!("line {}: {what}", no + 1));
        let mut tok = line.split_whitespace();
        match tok.next() {
            Some("v") => {
                let mut p = [0.0; 3];
                for c in &mut p {
                    let t = tok
                        .next()
                        .ok_or_else(|| at("a vertex needs three coordinates".into()))?;
                    *c = t
                        .parse::<f64>()
                        .ok()
                        .filter(|x| x.is_finite())
                        .ok_or_else(|| at(format!("{t:?} is not a finite number")))?;
                }
                vertices.push(p);
            }
            Some("f") => {
                let mut ids = Vec::new();
                for t in tok {
                    let first = t.split('/').next().unwrap_or("");
                    let i: i64 = first
                        .parse()
                        .map_err(|_| at(format!("{t:?} is not a vertex index")))?;
                    let n = vertices.len() as i64;
                    let k = if i > 0 { i - 1 } else { n + i };
                    if i == 0 || k < 0 || k >= n {
                        return Err(at(format!(
                            "vertex index {i} out of range ({n} vertices so far)"
                        )));
                    }
                    ids.push(k as u32);
                }
                if ids.len() < 3 {
                    return Err(at(format!("a face needs 3 vertices, got {}", ids.len())));
                }
                for k in 1..ids.len() - 1 {
                    triangles.push([ids[0], ids[k], ids[k + 1]]);
                }
            }
            _ => {}
        }
    }
    Ok((vertices, triangles))
}

fn read_ply(path: &Path) -> Result<Soup> {
    let mut r = PlyReader::open(path)?;
    let mut vertices = Vec::new();
    while let Some(v) = r.next_vertex()? {
        vertices.push(v.pos.map(f64::from));
    }
    let mut triangles = Vec::new();
    while let Some(t) = r.next_triangle()? {
        if t.iter().any(|&i| i as usize >= vertices.len()) {
            return Err(Error::input(
                path.display().to_string(),
                format!("a face refers to vertex {t:?} of {}", vertices.len()),
            ));
        }
        triangles.push(t);
    }
    Ok((vertices, triangles))
}

/// Reads binary STL (when the size is 84 + 50 × count) or ASCII STL.
pub fn read_stl(bytes: &[u8], name: &str) -> Result<Soup> {
    let mut vertices = Vec::new();
    let mut triangles = Vec::new();
    if bytes.len() >= 84 {
        let n = u32::from_le_bytes([bytes[80], bytes[81], bytes[82], bytes[83]]) as usize;
        if bytes.len() == 84 + 50 * n {
            for k in 0..n {
                let rec = &bytes[84 + 50 * k..84 + 50 * (k + 1)];
                let base = vertices.len() as u32;
                for c in 0..3 {
                    let f = |j: usize| {
                        let o = 12 + 12 * c + 4 * j;
                        f64::from(f32::from_le_bytes([
                            rec[o],
                            rec[o + 1],
                            rec[o + 2],
                            rec[o + 3],
                        ]))
                    };
                    vertices.push([f(0), f(1), f(2)]);
                }
                triangles.push([base, base + 1, base + 2]);
            }
            return Ok((vertices, triangles));
        }
    }
    let mut text = String::new();
    BufReader::new(bytes)
        .read_to_string(&mut text)
        .map_err(|_| {
            Error::input(
                name,
                "neither binary STL (size is not 84 + 50 × the triangle count) nor ASCII STL",
            )
        })?;
    if !text.trim_start().starts_with("solid") {
        return Err(Error::input(
            name,
            "neither binary STL (size is not 84 + 50 × the triangle count) nor ASCII STL (no 'solid')",
        ));
    }
    let mut corner = Vec::new();
    for (no, line) in text.lines().enumerate() {
        let mut tok = line.split_whitespace();
        match tok.next() {
            Some("vertex") => {
                let mut p = [0.0; 3];
                for c in &mut p {
                    *c = tok
                        .next()
                        .and_then(|t| t.parse::<f64>().ok())
                        .filter(|x| x.is_finite())
                        .ok_or_else(|| {
                            Error::input(name, format!("line {}: bad vertex", no + 1))
                        })?;
                }
                corner.push(p);
            }
            Some("endfacet") => {
                if corner.len() != 3 {
                    return Err(Error::input(
                        name,
                        format!(
                            "line {}: a facet needs 3 vertices, got {}",
                            no + 1,
                            corner.len()
                        ),
                    ));
                }
                let base = vertices.len() as u32;
                vertices.append(&mut corner);
                triangles.push([base, base + 1, base + 2]);
            }
            _ => {}
        }
    }
    Ok((vertices, triangles))
}

/// A truth mesh in τ space with a grid of cells for nearest-triangle queries.
#[derive(Clone, Debug)]
pub struct TruthMesh {
    /// Triangle corners in τ space.
    tris: Vec<[[f64; 3]; 3]>,
    /// Outward unit normals in τ space (zero for a degenerate triangle).
    normals: Vec<[f64; 3]>,
    lo: [f64; 3],
    cell: f64,
    dims: [usize; 3],
    cell_start: Vec<u32>,
    cell_tris: Vec<u32>,
    reversed: bool,
}

impl TruthMesh {
    /// Moves `mesh` to τ space and indexes it.
    pub fn new(mesh: &MeshData, frame: &VoxelFrame) -> Self {
        let tris: Vec<[[f64; 3]; 3]> = mesh
            .triangles
            .iter()
            .map(|t| t.map(|i| frame.apply(mesh.vertices[i as usize])))
            .collect();
        let volume: f64 = tris.iter().map(|t| dot(t[0], cross(t[1], t[2]))).sum();
        let reversed = volume < 0.0;
        let normals = tris
            .iter()
            .map(|t| {
                let n = cross(sub(t[1], t[0]), sub(t[2], t[0]));
                let l = len(n);
                let s = if reversed { -1.0 } else { 1.0 };
                if l > 0.0 {
                    n.map(|c| s * c / l)
                } else {
                    [0.0; 3]
                }
            })
            .collect();
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for t in &tris {
            for p in t {
                for d in 0..3 {
                    lo[d] = lo[d].min(p[d]);
                    hi[d] = hi[d].max(p[d]);
                }
            }
        }
        let mut cell = CELL_VOXELS;
        let dims_for =
            |cell: f64| [0, 1, 2].map(|d| (((hi[d] - lo[d]) / cell).floor() as usize + 1).max(1));
        let mut dims = dims_for(cell);
        while dims.iter().product::<usize>() > MAX_CELLS {
            cell *= 2.0;
            dims = dims_for(cell);
        }
        let cell_of =
            |p: f64, d: usize| (((p - lo[d]) / cell).floor().max(0.0) as usize).min(dims[d] - 1);
        // Two passes: count, then fill (compressed rows).
        let mut count = vec![0u32; dims.iter().product::<usize>() + 1];
        let fill = |pass: u8, count: &mut Vec<u32>, out: &mut Vec<u32>| {
            for (i, t) in tris.iter().enumerate() {
                let a = [0, 1, 2].map(|d| cell_of(t[0][d].min(t[1][d]).min(t[2][d]), d));
                let b = [0, 1, 2].map(|d| cell_of(t[0][d].max(t[1][d]).max(t[2][d]), d));
                for z in a[2]..=b[2] {
                    for y in a[1]..=b[1] {
                        for x in a[0]..=b[0] {
                            let c = (z * dims[1] + y) * dims[0] + x;
                            if pass == 0 {
                                count[c + 1] += 1;
                            } else {
                                out[count[c] as usize] = i as u32;
                                count[c] += 1;
                            }
                        }
                    }
                }
            }
        };
        let mut cell_tris = Vec::new();
        fill(0, &mut count, &mut cell_tris);
        for k in 1..count.len() {
            count[k] += count[k - 1];
        }
        let cell_start = count.clone();
        cell_tris = vec![0u32; *count.last().unwrap_or(&0) as usize];
        fill(1, &mut count, &mut cell_tris);
        TruthMesh {
            tris,
            normals,
            lo,
            cell,
            dims,
            cell_start,
            cell_tris,
            reversed,
        }
    }

    /// True if the mesh was inward-facing and its normals were reversed.
    pub fn reversed(&self) -> bool {
        self.reversed
    }

    /// Triangles in the mesh.
    pub fn len(&self) -> usize {
        self.tris.len()
    }

    /// True without triangles.
    pub fn is_empty(&self) -> bool {
        self.tris.is_empty()
    }

    /// Distance (τ) from `p` (τ space) to the nearest triangle, and its index.
    pub fn nearest(&self, p: [f64; 3]) -> Option<(f64, usize)> {
        let mut best: Option<(f64, usize)> = None;
        self.search(p, |d, t| {
            if best.is_none_or(|(b, bt)| d < b || (d == b && t < bt)) {
                best = Some((d, t));
            }
        });
        best
    }

    /// Signed distance (τ) from `p` (τ space) to the mesh, and the nearest
    /// triangle: positive outside (on the side the outward normals point to),
    /// negative inside. Where the nearest point is on an edge or a corner that
    /// several triangles share (equally near, within rounding), the sign is
    /// taken from the one whose plane `p` is farthest from, which is the
    /// correct side at any edge, convex or concave, and at ordinary corners.
    pub fn nearest_signed(&self, p: [f64; 3]) -> Option<(f64, usize)> {
        // (distance, triangle, plane distance)
        let mut best: Option<(f64, usize, f64)> = None;
        self.search(p, |d, t| {
            let h = dot(sub(p, self.tris[t][0]), self.normals[t]);
            let tol = 1e-9 * d.max(1e-6);
            best = match best {
                None => Some((d, t, h)),
                Some((b, _, _)) if d < b - tol => Some((d, t, h)),
                Some((b, bt, bh)) if d <= b + tol => {
                    if h.abs() > bh.abs() || (h.abs() == bh.abs() && t < bt) {
                        Some((d.min(b), t, h))
                    } else {
                        Some((d.min(b), bt, bh))
                    }
                }
                keep => keep,
            };
        });
        best.map(|(d, t, h)| (if h < 0.0 { -d } else { d }, t))
    }

    /// Visits, with its distance, every triangle in rings of cells around `p`
    /// until no triangle nearer than the nearest visited can remain.
    fn search(&self, p: [f64; 3], mut visit: impl FnMut(f64, usize)) {
        let cell = self.cell;
        let c = [0, 1, 2].map(|d| {
            let k = ((p[d] - self.lo[d]) / cell).floor();
            k.clamp(0.0, (self.dims[d] - 1) as f64) as i64
        });
        // How far p lies outside the grid's box: no triangle is nearer.
        let outside = (0..3)
            .map(|d| {
                let a = self.lo[d];
                let b = self.lo[d] + cell * self.dims[d] as f64;
                (a - p[d]).max(p[d] - b).max(0.0).powi(2)
            })
            .sum::<f64>()
            .sqrt();
        let max_ring = *self.dims.iter().max().unwrap_or(&1) as i64;
        let mut best = f64::INFINITY;
        for r in 0..=max_ring {
            for z in c[2] - r..=c[2] + r {
                for y in c[1] - r..=c[1] + r {
                    for x in c[0] - r..=c[0] + r {
                        let ring = (x - c[0]).abs().max((y - c[1]).abs()).max((z - c[2]).abs());
                        if ring != r {
                            continue;
                        }
                        if x < 0
                            || y < 0
                            || z < 0
                            || x >= self.dims[0] as i64
                            || y >= self.dims[1] as i64
                            || z >= self.dims[2] as i64
                        {
                            continue;
                        }
                        let k =
                            ((z as usize * self.dims[1]) + y as usize) * self.dims[0] + x as usize;
                        let (s, e) = (self.cell_start[k] as usize, self.cell_start[k + 1] as usize);
                        for &t in &self.cell_tris[s..e] {
                            let t = t as usize;
                            let d = point_triangle_distance(p, self.tris[t]);
                            best = best.min(d);
                            visit(d, t);
                        }
                    }
                }
            }
            // Cells of ring r + 1 lie at least r cells from p's own (or its
            // projection on the box, which is no farther from them).
            if best <= outside.max(r as f64 * cell) {
                break;
            }
        }
    }

    /// The outward unit normal (τ space) of triangle `t`.
    pub fn normal(&self, t: usize) -> [f64; 3] {
        self.normals[t]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cube() -> MeshData {
        let text = "v 0 0 0\nv 4 0 0\nv 4 4 0\nv 0 4 0\nv 0 0 4\nv 4 0 4\nv 4 4 4\nv 0 4 4\n\
                    f 1 4 3 2\nf 5 6 7 8\nf 1 2 6 5\nf 2/1 3/2 7/3 6/4\nf 3//1 4//1 8//1 7//1\nf -4 -1 4 1\n";
        let (v, t) = read_obj(text.as_bytes(), "cube.obj").unwrap();
        weld(v, t)
    }

    #[test]
    fn obj_faces_are_fan_split_and_bad_lines_refused() {
        let m = cube();
        assert_eq!((m.vertices.len(), m.triangles.len()), (8, 12));
        for bad in [
            "v 1 2\n",
            "v 0 0 0\nf 1 2 3\n",
            "v 0 0 0\nf 1 x 1\n",
            "v a 0 0\n",
        ] {
            let e = read_obj(bad.as_bytes(), "bad.obj").unwrap_err().to_string();
            assert!(e.contains("bad.obj") && e.contains("line"), "{e}");
        }
    }

    #[test]
    fn nearest_triangle_distance_in_voxels() {
        let m = cube();
        let frame = VoxelFrame::new([0.0; 3], [0.5, 0.5, 1.0]).unwrap();
        let t = TruthMesh::new(&m, &frame);
        assert!(!t.reversed());
        // (2, 2, 5) world = (4, 4, 5) τ: 1 voxel above the top face (z = 4 τ).
        let (d, i) = t.nearest(frame.apply([2.0, 2.0, 5.0])).unwrap();
        assert!((d - 1.0).abs() < 1e-12, "{d}");
        assert!(t.normal(i)[2] > 0.99);
        // Inside, nearer the x = 0 face: 0.5 world = 1 voxel along x.
        let (d, i) = t.nearest(frame.apply([0.5, 2.0, 2.0])).unwrap();
        assert!((d - 1.0).abs() < 1e-12, "{d}");
        assert!(t.normal(i)[0] < -0.99);
        // Far outside the grid's box.
        let (d, _) = t.nearest(frame.apply([40.0, 2.0, 2.0])).unwrap();
        assert!((d - 72.0).abs() < 1e-9, "{d}");
    }

    #[test]
    fn stl_binary_and_ascii_weld_to_the_same_mesh() {
        let ascii = "solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\n\
                     facet normal 0 0 1\nouter loop\nvertex 1 0 0\nvertex 1 1 0\nvertex 0 1 0\nendloop\nendfacet\nendsolid t\n";
        let (v, t) = read_stl(ascii.as_bytes(), "a.stl").unwrap();
        let a = weld(v, t);
        assert_eq!((a.vertices.len(), a.triangles.len()), (4, 2));
        let mut bin = vec![0u8; 80];
        bin.extend(2u32.to_le_bytes());
        for tri in [
            [[0f32, 0., 0.], [1., 0., 0.], [0., 1., 0.]],
            [[1., 0., 0.], [1., 1., 0.], [0., 1., 0.]],
        ] {
            bin.extend([0u8; 12]);
            for p in tri {
                for c in p {
                    bin.extend(c.to_le_bytes());
                }
            }
            bin.extend([0u8; 2]);
        }
        let (v, t) = read_stl(&bin, "b.stl").unwrap();
        assert_eq!(weld(v, t), a);
        assert!(read_stl(b"garbage", "c.stl").is_err());
    }
}
