//! The whole extraction on small volumes: fuzz bytes → dims 2–10 per axis, u8
//! samples, an isovalue and the method flags → `crease::pipeline::extract` from
//! an in-memory slice source into a checking in-memory sink. It must return a
//! mesh or an error, never panic, and the mesh must be well formed (exact
//! counts, triangle indices in range, finite positions, no repeated vertex).
#![no_main]

use crease::grad::GradientMode;
use crease::mesh::MeshSink;
use crease::pipeline::{extract, ExtractParams, Method};
use crease::progress::ProgressMode;
use crease::sharp::PlaneOffset;
use crease::volume::{Dtype, Endian, Grid, SliceSource, VolumeInfo};
use libfuzzer_sys::fuzz_target;
use std::path::PathBuf;

/// A small volume held in memory, served slice by slice.
struct Memory {
    info: VolumeInfo,
    data: Vec<f32>,
    z: usize,
}

impl SliceSource for Memory {
    fn info(&self) -> &VolumeInfo {
        &self.info
    }
    fn next_slice(&mut self, out: &mut [f32]) -> crease::Result<()> {
        let n = self.info.grid.slice_len();
        if self.z >= self.info.grid.dims[2] || out.len() != n {
            return Err(crease::Error::Other("bad slice request".into()));
        }
        out.copy_from_slice(&self.data[self.z * n..(self.z + 1) * n]);
        self.z += 1;
        Ok(())
    }
}

/// Checks the sink protocol and the mesh it receives.
#[derive(Default)]
struct Checker {
    announced: Option<(u64, u64)>,
    vertices: u64,
    triangles: u64,
    finished: bool,
}

impl MeshSink for Checker {
    fn begin(&mut self, v: u64, t: u64) -> crease::Result<()> {
        assert!(self.announced.is_none(), "begin twice");
        self.announced = Some((v, t));
        Ok(())
    }
    fn vertex(&mut self, pos: [f32; 3], class: u8) -> crease::Result<()> {
        assert!(pos.iter().all(|c| c.is_finite()), "vertex {pos:?}");
        assert!(class <= 2);
        self.vertices += 1;
        Ok(())
    }
    fn triangle(&mut self, t: [u32; 3]) -> crease::Result<()> {
        let (nv, _) = self.announced.expect("begin first");
        assert_eq!(self.vertices, nv, "triangles after all vertices");
        assert!(t.iter().all(|&i| (i as u64) < nv), "{t:?} of {nv}");
        assert!(t[0] != t[1] && t[1] != t[2] && t[0] != t[2], "{t:?}");
        self.triangles += 1;
        Ok(())
    }
    fn finish(&mut self) -> crease::Result<()> {
        assert_eq!(self.announced, Some((self.vertices, self.triangles)));
        self.finished = true;
        Ok(())
    }
}

fn scratch_dir() -> PathBuf {
    let base = if std::path::Path::new("/dev/shm").is_dir() {
        PathBuf::from("/dev/shm")
    } else {
        std::env::temp_dir()
    };
    let d = base.join(format!("crease-fuzz-{}-extract", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fuzz_target!(|data: &[u8]| {
    if data.len() < 6 {
        return;
    }
    let dims = [0, 1, 2].map(|i| 2 + (data[i] % 9) as usize);
    let iso = data[3] as f32 + (data[4] >> 6) as f32 * 0.25;
    let flags = data[4];
    let body = &data[5..];
    let n = dims[0] * dims[1] * dims[2];
    let values: Vec<f32> = (0..n).map(|i| body[i % body.len()] as f32).collect();
    let mut src = Memory {
        info: VolumeInfo {
            path: "fuzz".into(),
            grid: Grid::new(dims, [1.0, 1.0, 1.0 + (flags >> 5 & 1) as f64 * 0.5]),
            dtype: Dtype::U8,
            endian: Endian::Little,
            format: "memory".into(),
            components: 1,
        },
        data: values,
        z: 0,
    };
    let mut params = ExtractParams {
        iso,
        method: [
            Method::Mergesharp,
            Method::Dc,
            Method::Mc,
            Method::Mergesharp,
        ][(flags & 3) as usize],
        merge: flags & 4 == 0,
        threads: 1,
        temp_dir: Some(scratch_dir()),
        progress: ProgressMode::Quiet,
        ..ExtractParams::default()
    };
    if flags & 8 != 0 {
        params.grad.mode = GradientMode::Central;
    }
    if flags & 16 != 0 {
        params.position.plane_offset = PlaneOffset::Vertex;
    }
    let mut sink = Checker::default();
    if let Ok(report) = extract(&mut src, None, &params, &mut sink) {
        assert!(
            sink.finished,
            "extract returned Ok without finishing the mesh"
        );
        assert_eq!(report.mesh.vertices, sink.vertices);
        assert_eq!(report.mesh.triangles, sink.triangles);
    }
});
