//! An in-memory volume to an in-memory mesh, then its sharp edges and a file.
//!
//! ```sh
//! cargo run --release --example array_to_mesh -- [OUT.ply]
//! ```
//!
//! The volume is a 20×20×20 `u16` array holding a box of 1000s (half-length
//! 5.3 voxels along x, 4.2 along y and z) with a one-voxel linear ramp at its
//! faces, as a CT scan's blur would leave it: MERGESHARP puts its 8 corners
//! and 12 edges on mesh vertices and edges.

use crease::{Extractor, Input, VolumeView};

fn main() -> crease::Result<()> {
    let n = 20usize;
    let c = (n as f32 - 1.0) / 2.0;
    let mut data = vec![0u16; n * n * n];
    for z in 0..n {
        for y in 0..n {
            for x in 0..n {
                let d = ((x as f32 - c).abs() - 5.3)
                    .max((y as f32 - c).abs() - 4.2)
                    .max((z as f32 - c).abs() - 4.2);
                data[x + n * (y + n * z)] = (1000.0 * (0.5 - d).clamp(0.0, 1.0)) as u16;
            }
        }
    }
    // x fastest, then y, then z (a NumPy array shaped (Z, Y, X) in C order).
    let view = VolumeView::new(&data, [n, n, n])?.spacing([0.5, 0.5, 0.5]);
    let (mesh, run) = Extractor::new().iso(500.0).to_mesh(Input::array(view))?;
    let corners = mesh.sharp.iter().filter(|&&c| c == 2).count();
    let edges = mesh.sharp_edges()?;
    println!(
        "{} vertices, {} triangles, {corners} corners, {} sharp edges (isovalue {})",
        mesh.vertices.len(),
        mesh.triangles.len(),
        edges.len(),
        run.isovalue
    );
    if let Some(out) = std::env::args().nth(1) {
        mesh.save(&out)?;
        println!("wrote {out}");
    }
    Ok(())
}
