//! `crease._crease`: the native half of the Python package. The public API,
//! its argument checks and docstrings live in `crease/__init__.py`; these
//! functions take arrays already in a supported dtype, native byte order and
//! aligned, and return plain arrays and the report as JSON text.

use crease::grad::GradientMode;
use crease::mesh::sharp_edges::SharpEdgeParams;
use crease::volume::{Dtype, Endian, RawLayout};
use crease::{Error, Extraction, Extractor, Input, Mesh, Method, ProgressEvent, VolumeView};
use numpy::ndarray::ArrayView3;
use numpy::{
    Element, IntoPyArray, PyArray1, PyArray2, PyArray3, PyArrayMethods, PyReadonlyArray1,
    PyReadonlyArray2, PyUntypedArray, PyUntypedArrayMethods,
};
use pyo3::exceptions::{
    PyFileNotFoundError, PyIsADirectoryError, PyKeyboardInterrupt, PyOSError, PyPermissionError,
    PyRuntimeError, PyValueError,
};
use pyo3::prelude::*;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// crease's error as the Python exception the package documents: bad
/// parameters and arrays `ValueError`, files `OSError` (its subclasses for
/// a missing file or a refused permission), a stop `KeyboardInterrupt`.
fn to_py(e: Error) -> PyErr {
    let msg = e.to_string();
    match &e {
        // Output paths crease refuses up front (a missing folder, a folder
        // given as the file) are usage errors on the command line, file
        // errors here.
        Error::Usage(m) if m.contains("cannot write the output: directory") => {
            PyFileNotFoundError::new_err(msg)
        }
        Error::Usage(m) if m.ends_with("is a directory; give a file name for the output") => {
            PyIsADirectoryError::new_err(msg)
        }
        Error::Usage(_) => PyValueError::new_err(msg),
        Error::Input { path, msg: m } => {
            if path == "array" || path == "reader" {
                PyValueError::new_err(msg)
            } else if m.starts_with("file not found") {
                PyFileNotFoundError::new_err(msg)
            } else {
                PyOSError::new_err(msg)
            }
        }
        Error::Io { err, .. } => match err.kind() {
            std::io::ErrorKind::NotFound => PyFileNotFoundError::new_err(msg),
            std::io::ErrorKind::PermissionDenied => PyPermissionError::new_err(msg),
            _ => PyOSError::new_err(msg),
        },
        Error::Interrupted(_) => PyKeyboardInterrupt::new_err(msg),
        Error::Other(_) => PyRuntimeError::new_err(msg),
    }
}

/// The options every extraction takes, as `crease extract` spells them.
struct Options {
    level: Option<f32>,
    spacing: Option<[f64; 3]>,
    gradient: String,
    method: String,
    paper: bool,
    threads: usize,
    progress: Option<Py<PyAny>>,
}

impl Options {
    /// The library's extractor, parameters checked.
    fn extractor(&self) -> PyResult<Extractor> {
        let mut x = Extractor::new().threads(self.threads);
        x = x.gradient(match self.gradient.as_str() {
            "reliable" => GradientMode::Reliable,
            "central" => GradientMode::Central,
            g => {
                return Err(PyValueError::new_err(format!(
                    "gradient must be 'reliable' or 'central', got {g:?}"
                )))
            }
        });
        x = x.method(match self.method.as_str() {
            "mergesharp" => Method::Mergesharp,
            "dc" => Method::Dc,
            "mc" => Method::Mc,
            m => {
                return Err(PyValueError::new_err(format!(
                    "method must be 'mergesharp', 'dc' or 'mc', got {m:?}"
                )))
            }
        });
        if self.paper {
            x = x.paper();
        }
        if let Some(s) = self.spacing {
            x = x.spacing(s);
        }
        if let Some(l) = self.level {
            if !l.is_finite() {
                return Err(PyValueError::new_err(format!(
                    "level must be a finite number, got {l}"
                )));
            }
            x = x.iso(l);
        }
        Ok(x)
    }
}

/// What the watcher learnt: an exception raised by the progress callable or
/// by a signal handler (Ctrl-C), to re-raise once the run has stopped.
#[derive(Default)]
struct Stop {
    flag: AtomicBool,
    error: Mutex<Option<PyErr>>,
}

impl Stop {
    fn set(&self, e: PyErr) {
        if let Ok(mut slot) = self.error.lock() {
            slot.get_or_insert(e);
        }
        self.flag.store(true, Ordering::SeqCst);
    }

    fn take(&self) -> Option<PyErr> {
        self.error.lock().ok().and_then(|mut s| s.take())
    }
}

/// Runs `job` with the GIL released, on a scoped thread, while this thread
/// checks for signals (Ctrl-C) ten times a second; the progress callable
/// (if any) is called with the GIL from the reader's thread. An exception
/// from either stops the run and is raised here.
fn run_detached<T: Send>(
    py: Python<'_>,
    extractor: Extractor,
    progress: Option<Py<PyAny>>,
    job: impl FnOnce(&mut Extractor) -> crease::Result<T> + Send,
) -> PyResult<T> {
    let stop = Arc::new(Stop::default());
    let s = Arc::clone(&stop);
    let mut extractor = extractor.on_progress(move |e: ProgressEvent| {
        if s.flag.load(Ordering::SeqCst) {
            return false;
        }
        if let Some(cb) = &progress {
            let r = Python::attach(|py| cb.call1(py, (e.stage.name(), e.done, e.total)).map(drop));
            if let Err(err) = r {
                s.set(err);
                return false;
            }
        }
        true
    });
    let result = py.detach(|| {
        std::thread::scope(|scope| {
            let worker = scope.spawn(|| job(&mut extractor));
            while !worker.is_finished() {
                std::thread::sleep(Duration::from_millis(50));
                if let Err(e) = Python::attach(|py| py.check_signals()) {
                    stop.set(e);
                }
            }
            worker.join()
        })
    });
    let result = result.map_err(|_| PyRuntimeError::new_err("crease: the extraction panicked"))?;
    match result {
        Ok(v) => Ok(v),
        Err(e) => Err(stop.take().unwrap_or_else(|| to_py(e))),
    }
}

/// The mesh as numpy arrays (moved, not copied): vertices (N, 3) float32,
/// faces (M, 3) uint32, sharp (N,) uint8.
type MeshArrays<'py> = (
    Bound<'py, PyArray2<f32>>,
    Bound<'py, PyArray2<u32>>,
    Bound<'py, PyArray1<u8>>,
);

fn mesh_arrays(py: Python<'_>, mesh: Mesh) -> PyResult<MeshArrays<'_>> {
    let (nv, nt) = (mesh.vertices.len(), mesh.triangles.len());
    let v = mesh
        .vertices
        .into_flattened()
        .into_pyarray(py)
        .reshape([nv, 3])?;
    let f = mesh
        .triangles
        .into_flattened()
        .into_pyarray(py)
        .reshape([nt, 3])?;
    Ok((v, f, mesh.sharp.into_pyarray(py)))
}

fn report_text(run: &Extraction, copied: Option<&str>) -> String {
    let mut v = run.report_json();
    v["input"]["copied"] = copied.into();
    v.to_string()
}

/// A view of `a` (shaped (Z, Y, X), any strides) as crease's (x, y, z) volume,
/// borrowing numpy's memory.
fn view_of<'a, T: Element + crease::Sample>(
    a: &'a ArrayView3<'a, T>,
) -> crease::Result<VolumeView<'a, T>> {
    let shape = a.shape();
    let strides = a.strides();
    let dims = [shape[2], shape[1], shape[0]];
    let st = [strides[2], strides[1], strides[0]];
    if dims.contains(&0) {
        return VolumeView::with_strides(&[], dims, st, 0);
    }
    let (mut lo, mut hi) = (0isize, 0isize);
    for (&n, &s) in dims.iter().zip(st.iter()) {
        let reach = (n as isize - 1) * s;
        if reach < 0 {
            lo += reach;
        } else {
            hi += reach;
        }
    }
    let len = (hi - lo + 1) as usize;
    // SAFETY: numpy guarantees every element (z, y, x) of the array lies at
    // ptr + x·sx + y·sy + z·sz inside one allocation, so the span from the
    // lowest to the highest element address is valid, initialised memory of
    // T (the caller checked alignment and byte order). The borrow guard
    // outlives the view, and the array is documented as not to be modified
    // while the extraction runs.
    let data = unsafe { std::slice::from_raw_parts(a.as_ptr().offset(lo), len) };
    VolumeView::with_strides(data, dims, st, (-lo) as usize)
}

/// Runs one extraction on a typed array.
fn extract_typed<'py, T: Element + crease::Sample>(
    py: Python<'py>,
    array: &Bound<'py, PyArray3<T>>,
    opts: &Options,
    copied: Option<&str>,
) -> PyResult<(MeshArrays<'py>, String)> {
    let guard = array.readonly();
    let a = guard.as_array();
    let view = view_of(&a).map_err(to_py)?.finite_only(true);
    let extractor = opts.extractor()?;
    let (mesh, run) = run_detached(
        py,
        extractor,
        opts.progress.as_ref().map(|p| p.clone_ref(py)),
        |x| {
            let input = Input::array(view);
            // ISO50 once, here, so that the message can name `level`.
            match x.resolve_iso(&input)? {
                Some(v) => *x = std::mem::take(x).iso(v),
                None => {
                    return Err(Error::Usage(
                        "level=None asks for ISO50 (midway between the background and \
                         material peaks of the histogram), but the volume's histogram has no \
                         two peaks: pass level=VALUE"
                            .into(),
                    ))
                }
            }
            x.to_mesh(input)
        },
    )?;
    let text = report_text(&run, copied);
    Ok((mesh_arrays(py, mesh)?, text))
}

/// `extract(volume, level, spacing, gradient, method, paper, threads,
/// progress, copied)`: mesh arrays and report JSON of a 3-D array.
#[pyfunction]
#[pyo3(signature = (volume, level, spacing, gradient, method, paper, threads, progress, copied))]
#[allow(clippy::too_many_arguments)]
fn extract_array<'py>(
    py: Python<'py>,
    volume: &Bound<'py, PyUntypedArray>,
    level: Option<f32>,
    spacing: (f64, f64, f64),
    gradient: String,
    method: String,
    paper: bool,
    threads: usize,
    progress: Option<Py<PyAny>>,
    copied: Option<String>,
) -> PyResult<(MeshArrays<'py>, String)> {
    // numpy order (Z, Y, X): spacing (dz, dy, dx); crease's is (x, y, z).
    let opts = Options {
        level,
        spacing: Some([spacing.2, spacing.1, spacing.0]),
        gradient,
        method,
        paper,
        threads,
        progress,
    };
    let copied = copied.as_deref();
    macro_rules! try_type {
        ($($t:ty),*) => {
            $(if let Ok(a) = volume.cast::<PyArray3<$t>>() {
                return extract_typed(py, a, &opts, copied);
            })*
        };
    }
    try_type!(u8, i8, u16, i16, u32, i32, u64, i64, f32, f64);
    Err(PyValueError::new_err(format!(
        "volume: unsupported array (ndim {}, dtype {}): expected a 3-D array of an integer \
         or float dtype",
        volume.ndim(),
        volume.dtype()
    )))
}

fn parse_dtype(s: Option<&str>) -> PyResult<Option<Dtype>> {
    s.map(|s| {
        let name = match s {
            "uint8" => "u8",
            "int8" => "i8",
            "uint16" => "u16",
            "int16" => "i16",
            "uint32" => "u32",
            "int32" => "i32",
            "float32" => "f32",
            "float64" => "f64",
            other => other,
        };
        Dtype::from_name(name).ok_or_else(|| {
            PyValueError::new_err(format!(
                "dtype must be one of u8 i8 u16 i16 u32 i32 f32 f64 (or the numpy names), got {s:?}"
            ))
        })
    })
    .transpose()
}

/// `extract_file(path, out, level, dims, dtype, endian, header_bytes,
/// spacing, gradient, method, paper, threads, progress)`: streams the file
/// like `crease extract`; the mesh arrays when `out` is None, and the report.
#[pyfunction]
#[pyo3(signature = (path, out, level, dims, dtype, endian, header_bytes, spacing, gradient, method, paper, threads, progress))]
#[allow(clippy::too_many_arguments)]
fn extract_file<'py>(
    py: Python<'py>,
    path: String,
    out: Option<String>,
    level: Option<f32>,
    dims: Option<(usize, usize, usize)>,
    dtype: Option<String>,
    endian: Option<String>,
    header_bytes: Option<u64>,
    spacing: Option<(f64, f64, f64)>,
    gradient: String,
    method: String,
    paper: bool,
    threads: usize,
    progress: Option<Py<PyAny>>,
) -> PyResult<(Option<MeshArrays<'py>>, String)> {
    let endian = match endian.as_deref() {
        None => None,
        Some("little") | Some("<") => Some(Endian::Little),
        Some("big") | Some(">") => Some(Endian::Big),
        Some(e) => {
            return Err(PyValueError::new_err(format!(
                "endian must be 'little' or 'big', got {e:?}"
            )))
        }
    };
    let layout = RawLayout {
        dims: dims.map(|(x, y, z)| [x, y, z]),
        dtype: parse_dtype(dtype.as_deref())?,
        endian,
        header_bytes,
        ..RawLayout::default()
    };
    let opts = Options {
        level,
        spacing: spacing.map(|(x, y, z)| [x, y, z]),
        gradient,
        method,
        paper,
        threads,
        progress,
    };
    let extractor = opts.extractor()?;
    let (mesh, run) = run_detached(
        py,
        extractor,
        opts.progress.as_ref().map(|p| p.clone_ref(py)),
        |x| {
            let input = Input::with_layout(&path, layout);
            if path == "-" && level.is_none() {
                return Err(Error::Usage(
                    "reading stdin needs level=VALUE: the default (ISO50) takes an extra pass \
                 over the input for its histogram and stdin can be read only once"
                        .into(),
                ));
            }
            if level.is_none() {
                match x.resolve_iso(&input)? {
                    Some(v) => *x = std::mem::take(x).iso(v),
                    None => {
                        return Err(Error::input(
                            &path,
                            "level=None asks for ISO50 (midway between the background and \
                             material peaks of the histogram), but the histogram has no two \
                             peaks: pass level=VALUE",
                        ))
                    }
                }
            }
            match &out {
                Some(o) => x.to_file(input, o).map(|r| (None, r)),
                None => x.to_mesh(input).map(|(m, r)| (Some(m), r)),
            }
        },
    )?;
    let text = report_text(&run, None);
    let arrays = mesh.map(|m| mesh_arrays(py, m)).transpose()?;
    Ok((arrays, text))
}

/// The mesh of three arrays, checked.
fn mesh_from(
    vertices: PyReadonlyArray2<'_, f32>,
    faces: PyReadonlyArray2<'_, u32>,
    sharp: PyReadonlyArray1<'_, u8>,
) -> PyResult<Mesh> {
    let v = vertices.as_array();
    let f = faces.as_array();
    if v.ncols() != 3 || f.ncols() != 3 {
        return Err(PyValueError::new_err(format!(
            "vertices must be (N, 3) and faces (M, 3), got {:?} and {:?}",
            v.shape(),
            f.shape()
        )));
    }
    let mesh = Mesh {
        vertices: v.rows().into_iter().map(|r| [r[0], r[1], r[2]]).collect(),
        triangles: f.rows().into_iter().map(|r| [r[0], r[1], r[2]]).collect(),
        sharp: sharp.as_array().to_vec(),
    };
    mesh.validate().map_err(to_py)?;
    Ok(mesh)
}

/// `save_mesh(path, vertices, faces, sharp)`: writes any crease mesh format.
#[pyfunction]
fn save_mesh(
    py: Python<'_>,
    path: String,
    vertices: PyReadonlyArray2<'_, f32>,
    faces: PyReadonlyArray2<'_, u32>,
    sharp: PyReadonlyArray1<'_, u8>,
) -> PyResult<()> {
    let mesh = mesh_from(vertices, faces, sharp)?;
    py.detach(|| mesh.save(&path)).map_err(to_py)
}

/// `sharp_edges(vertices, faces, sharp, angle, selective)`: the sharp-edge
/// graph's edges as (K, 2) uint32 vertex indices.
#[pyfunction]
fn sharp_edges<'py>(
    py: Python<'py>,
    vertices: PyReadonlyArray2<'py, f32>,
    faces: PyReadonlyArray2<'py, u32>,
    sharp: PyReadonlyArray1<'py, u8>,
    angle: f64,
    selective: bool,
) -> PyResult<Bound<'py, PyArray2<u32>>> {
    let mesh = mesh_from(vertices, faces, sharp)?;
    let params = SharpEdgeParams {
        sharp_angle_deg: angle,
        selective,
        ..SharpEdgeParams::default()
    };
    let edges = py
        .detach(|| {
            mesh.sharp_graph(&params)
                .map(|g| crease::api::graph_edges_as_mesh_ids(&g))
        })
        .map_err(|e| match e {
            Error::Usage(_) => {
                PyValueError::new_err(e.to_string().replace("--sharp-angle", "angle"))
            }
            e => to_py(e),
        })?;
    let k = edges.len();
    edges.into_flattened().into_pyarray(py).reshape([k, 2])
}

/// The options of a step (the level comes from the plan after `plan_steps`).
fn step_options(
    level: Option<f32>,
    gradient: String,
    method: String,
    paper: bool,
    threads: usize,
) -> Options {
    Options {
        level,
        spacing: None,
        gradient,
        method,
        paper,
        threads,
        progress: None,
    }
}

/// `plan_steps(path, workdir, parts, level, gradient, method, paper,
/// threads)`: the plan of a run cut into `parts` slab parts, written to
/// `workdir`; its JSON text.
#[pyfunction]
#[pyo3(signature = (path, workdir, parts, level, gradient, method, paper, threads))]
#[allow(clippy::too_many_arguments)]
fn plan_steps(
    py: Python<'_>,
    path: String,
    workdir: String,
    parts: usize,
    level: Option<f32>,
    gradient: String,
    method: String,
    paper: bool,
    threads: usize,
) -> PyResult<String> {
    let x = step_options(level, gradient, method, paper, threads).extractor()?;
    py.detach(|| {
        let plan = x.plan(Input::path(&path), parts)?;
        plan.write(std::path::Path::new(&workdir))?;
        serde_json::to_string(&plan).map_err(|e| Error::Other(e.to_string()))
    })
    .map_err(to_py)
}

/// `volume_dims(path)`: the grid size of a volume file (its header only).
#[pyfunction]
fn volume_dims(py: Python<'_>, path: String) -> PyResult<(usize, usize, usize)> {
    py.detach(|| {
        let src = crease::volume::open(&path, &Default::default())?;
        let [x, y, z] = src.info().grid.dims;
        Ok((x, y, z))
    })
    .map_err(to_py)
}

/// `slab_step(path, workdir, k, gradient, method, paper, threads, progress)`:
/// pass 1 of slab part k; its counts as JSON text. `progress(stage, done,
/// total)` is called after each slice read (an exception stops the step).
#[pyfunction]
#[pyo3(signature = (path, workdir, k, gradient, method, paper, threads, progress=None))]
#[allow(clippy::too_many_arguments)]
fn slab_step(
    py: Python<'_>,
    path: String,
    workdir: String,
    k: usize,
    gradient: String,
    method: String,
    paper: bool,
    threads: usize,
    progress: Option<Py<PyAny>>,
) -> PyResult<String> {
    let x = step_options(None, gradient, method, paper, threads).extractor()?;
    run_detached(py, x, progress, |x| {
        let c = x.slab(Input::path(&path), &workdir, k)?;
        serde_json::to_string(&c).map_err(|e| Error::Other(e.to_string()))
    })
}

/// `select_step(workdir, gradient, method, paper, threads)`: the global
/// selection; (candidates, selected).
#[pyfunction]
#[pyo3(signature = (workdir, gradient, method, paper, threads))]
fn select_step(
    py: Python<'_>,
    workdir: String,
    gradient: String,
    method: String,
    paper: bool,
    threads: usize,
) -> PyResult<(u64, u64)> {
    let x = step_options(None, gradient, method, paper, threads).extractor()?;
    py.detach(|| x.select(&workdir).map(|s| (s.candidates, s.selected)))
        .map_err(to_py)
}

/// `stitch_step(workdir, out, gradient, method, paper, threads, keep,
/// progress)`: the mesh file; the report's mesh counts as JSON text.
/// `progress(stage, done, total)` is called as vertices and triangles are
/// written (an exception stops the step, and nothing is written).
#[pyfunction]
#[pyo3(signature = (workdir, out, gradient, method, paper, threads, keep, progress=None))]
#[allow(clippy::too_many_arguments)]
fn stitch_step(
    py: Python<'_>,
    workdir: String,
    out: String,
    gradient: String,
    method: String,
    paper: bool,
    threads: usize,
    keep: bool,
    progress: Option<Py<PyAny>>,
) -> PyResult<String> {
    let x = step_options(None, gradient, method, paper, threads).extractor()?;
    run_detached(py, x, progress, |x| {
        let r = x.stitch(&workdir, &out)?;
        if !keep {
            crease::api::steps::remove_parts(std::path::Path::new(&workdir))?;
        }
        let v =
            serde_json::json!({"mesh": r.mesh, "gradients": r.gradients, "selection": r.selection});
        Ok(v.to_string())
    })
}

/// `remove_parts(workdir)`: removes the parts, the selection and the
/// temporary files of killed steps (the plan stays).
#[pyfunction]
fn remove_parts(py: Python<'_>, workdir: String) -> PyResult<()> {
    py.detach(|| crease::api::steps::remove_parts(std::path::Path::new(&workdir)))
        .map_err(to_py)
}

/// The native module.
#[pymodule]
fn _crease(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(extract_array, m)?)?;
    m.add_function(wrap_pyfunction!(extract_file, m)?)?;
    m.add_function(wrap_pyfunction!(save_mesh, m)?)?;
    m.add_function(wrap_pyfunction!(sharp_edges, m)?)?;
    m.add_function(wrap_pyfunction!(plan_steps, m)?)?;
    m.add_function(wrap_pyfunction!(volume_dims, m)?)?;
    m.add_function(wrap_pyfunction!(slab_step, m)?)?;
    m.add_function(wrap_pyfunction!(select_step, m)?)?;
    m.add_function(wrap_pyfunction!(stitch_step, m)?)?;
    m.add_function(wrap_pyfunction!(remove_parts, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
