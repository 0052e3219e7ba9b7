//! `crease info MESH`: counts, bounding box, sharp classes, and whether the mesh
//! is closed and manifold (see [`crate::mesh::info`]). `info` dispatches here
//! when the input's extension is a mesh format.

use crate::mesh::info::{inspect_mesh_file, InspectParams, MeshSummary};
use crate::{Error, Result};
use serde::Serialize;
use std::path::Path;

/// Summarises the mesh at `path` and prints it as text or one JSON object.
pub fn run(path: &Path, json: bool) -> Result<()> {
    let s = inspect_mesh_file(path, &InspectParams::default())?;
    let format = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default();
    if json {
        // Serialised directly (not through a `Value`) so f32 keep their shortest form.
        let out = JsonOut {
            path: path.display().to_string(),
            format: &format,
            summary: &s,
        };
        let text = serde_json::to_string_pretty(&out).map_err(|e| Error::Other(e.to_string()))?;
        println!("{text}");
    } else {
        print!("{}", text(path, &format, &s));
    }
    Ok(())
}

/// The `--json` object: the summary with the file and its format.
#[derive(Serialize)]
struct JsonOut<'a> {
    path: String,
    format: &'a str,
    #[serde(flatten)]
    summary: &'a MeshSummary,
}

/// "1 edge" / "2 edges".
fn count(n: u64, what: &str) -> String {
    format!("{n} {what}{}", if n == 1 { "" } else { "s" })
}

/// The summary as aligned lines of text.
pub fn text(path: &Path, format: &str, s: &MeshSummary) -> String {
    let mut t = format!("mesh      {} ({format})\n", path.display());
    t += &format!("vertices  {}\ntriangles {}\n", s.vertices, s.triangles);
    match &s.bounding_box {
        Some(b) => {
            let [x, y, z] = b.size();
            t += &format!(
                "bbox      ({}, {}, {}) .. ({}, {}, {})   size {x} x {y} x {z} (world units)\n",
                b.min[0], b.min[1], b.min[2], b.max[0], b.max[1], b.max[2]
            );
        }
        None => t += "bbox      none (no vertices)\n",
    }
    match &s.sharp {
        Some(c) => {
            t += &format!(
                "sharp     {} smooth, {} on sharp edges, {} sharp corners",
                c.smooth, c.edge, c.corner
            );
            if c.other > 0 {
                t += &format!(", {} with other values", c.other);
            }
            t += "\n";
        }
        None => t += "sharp     no 'sharp' vertex property (not written by crease extract)\n",
    }
    t += &format!(
        "edges     {}: {} boundary, {} non-manifold, {}\n",
        s.edges,
        s.boundary_edges,
        s.non_manifold_edges,
        count(s.inconsistent_edges, "orientation flip")
    );
    t += &format!(
        "degenerate {} ({} with a repeated vertex)\n",
        count(s.degenerate_triangles, "triangle"),
        s.repeated_vertex_triangles
    );
    t += &if s.closed {
        "closed    yes: every edge has exactly two triangles\n".to_string()
    } else if s.triangles == 0 {
        "closed    no: no triangles\n".to_string()
    } else {
        format!(
            "closed    no: {} and {}\n",
            count(s.boundary_edges, "boundary edge"),
            count(s.non_manifold_edges, "non-manifold edge")
        )
    };
    t += &if s.manifold {
        "manifold  yes: no edge has more than two triangles, and neighbours are consistently oriented\n"
            .to_string()
    } else {
        format!(
            "manifold  no: {} (more than two triangles) and {} (neighbours oriented oppositely)\n",
            count(s.non_manifold_edges, "non-manifold edge"),
            count(s.inconsistent_edges, "orientation flip")
        )
    };
    t
}
