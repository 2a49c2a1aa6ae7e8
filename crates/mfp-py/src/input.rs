//! Conversion of Python arguments into `mfp-core` inputs. Everything a caller can get wrong is
//! refused here with a `ValueError` that names the argument and the expected shape, before any
//! computation starts; nothing in this module panics on user input.

use numpy::ndarray::ArrayD;
use numpy::{Element, PyArrayMethods, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyInt, PyString};

use std::cell::RefCell;

use mfp_core::{
    Agent, ContextImage, MfpError, Model, NeighborPolicy, Path2, Prediction, Rollout, Scene,
    Workspace,
};

thread_local! {
    /// Per-thread buffers of the core, so repeated predictions of similar scenes allocate little.
    static WORKSPACE: RefCell<Workspace> = RefCell::new(Workspace::default());
    /// The same for `threads=1`: everything on the calling thread, no pool.
    static SEQUENTIAL: RefCell<Workspace> = RefCell::new(Workspace::with_threads(1));
}

/// The rollouts offered to Python.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    Interactive,
    Independent,
}

impl Kind {
    pub fn name(self) -> &'static str {
        match self {
            Kind::Interactive => "interactive",
            Kind::Independent => "independent",
        }
    }
}

pub fn value_error(msg: impl Into<String>) -> PyErr {
    PyValueError::new_err(msg.into())
}

/// `(3, 8, 2)`, like numpy prints shapes.
pub fn shape_str(shape: &[usize]) -> String {
    match shape {
        [one] => format!("({one},)"),
        _ => {
            let parts: Vec<String> = shape.iter().map(|d| d.to_string()).collect();
            format!("({})", parts.join(", "))
        }
    }
}

fn type_name(obj: &Bound<'_, PyAny>) -> String {
    obj.get_type()
        .name()
        .map(|n| n.to_string())
        .unwrap_or_else(|_| "?".to_string())
}

pub fn parse_rollout(obj: Option<&Bound<'_, PyAny>>) -> PyResult<Kind> {
    let Some(obj) = obj else {
        return Ok(Kind::Interactive);
    };
    let text: Option<String> = obj.extract().ok();
    match text.as_deref() {
        Some("interactive") => Ok(Kind::Interactive),
        Some("independent") => Ok(Kind::Independent),
        _ => Err(value_error(format!(
            "rollout: expected 'interactive' or 'independent', got {}",
            obj.repr()
                .map(|r| r.to_string())
                .unwrap_or_else(|_| type_name(obj))
        ))),
    }
}

/// A numpy array of `T` that can be read in place: its data pointer aligned for `T` and every
/// stride a multiple of the item size. Views such as a field of a structured array (strides of
/// 9 or 12 bytes for 8-byte floats) or arrays over an offset buffer are neither; rust-numpy
/// divides their strides by the item size and would read the wrong elements (and misaligned
/// ones), so those go through a numpy copy instead.
pub fn readable_in_place<'py, T: Element>(
    obj: &Bound<'py, PyAny>,
) -> Option<PyReadonlyArrayDyn<'py, T>> {
    let a = obj.extract::<PyReadonlyArrayDyn<'_, T>>().ok()?;
    let size = std::mem::size_of::<T>() as isize;
    let aligned = (a.data() as usize).is_multiple_of(std::mem::align_of::<T>());
    (aligned && a.strides().iter().all(|s| s % size == 0)).then_some(a)
}

/// `threads`: None or 0 (rayon's pool) → false, 1 (the calling thread only) → true.
pub fn parse_threads(obj: Option<&Bound<'_, PyAny>>) -> PyResult<bool> {
    let Some(obj) = obj.filter(|o| !o.is_none()) else {
        return Ok(false);
    };
    let repr = || {
        obj.repr()
            .map(|r| r.to_string())
            .unwrap_or_else(|_| type_name(obj))
    };
    if !obj.is_instance_of::<PyInt>() && obj.getattr("__index__").is_err() {
        return Err(PyTypeError::new_err(format!(
            "threads: expected None, 0 (all cores) or 1 (calling thread), got {}",
            type_name(obj)
        )));
    }
    match obj.extract::<i64>() {
        Ok(0) => Ok(false),
        Ok(1) => Ok(true),
        _ => Err(value_error(format!(
            "threads: expected None, 0 (all cores) or 1 (calling thread), got {}",
            repr()
        ))),
    }
}

/// Any float array-like (numpy array of any dtype, layout and strides, nested lists) as an
/// owned f64 array. Well-formed f64 and f32 numpy arrays are read in place; everything else
/// goes through a C-order `numpy.array(obj, dtype=float64)` copy.
pub fn float_array(obj: &Bound<'_, PyAny>, name: &str, expected: &str) -> PyResult<ArrayD<f64>> {
    if let Some(a) = readable_in_place::<f64>(obj) {
        return Ok(a.as_array().to_owned());
    }
    if let Some(a) = readable_in_place::<f32>(obj) {
        return Ok(a.as_array().mapv(f64::from));
    }
    if obj.is_instance_of::<PyString>() || obj.is_instance_of::<PyBytes>() || obj.is_none() {
        return Err(value_error(format!(
            "{name}: expected a float array of shape {expected}, got {}",
            type_name(obj)
        )));
    }
    let py = obj.py();
    let np = py.import("numpy")?;
    let cannot = |e: PyErr| {
        value_error(format!(
            "{name}: expected a float array of shape {expected}; cannot convert {} to one: {}",
            type_name(obj),
            e.value(py)
        ))
    };
    // numpy infers the dtype first, so that lists, memoryviews and `__array__` objects get the
    // same check as arrays: complex values are refused, not cut to their real part, and strings
    // are refused, not parsed.
    let inferred = np.call_method1("asarray", (obj,)).map_err(cannot)?;
    let dtype = inferred.getattr("dtype")?;
    let kind: String = dtype.getattr("kind")?.extract()?;
    if !matches!(kind.as_str(), "b" | "i" | "u" | "f" | "O") {
        return Err(value_error(format!(
            "{name}: expected a real-valued float array of shape {expected}, got dtype {}",
            dtype.str()?
        )));
    }
    if kind == "O" {
        check_real_objects(&inferred, name)?;
    }
    // A fresh C-order copy, aligned by numpy, even when `obj` already is a float64 array.
    let kwargs = PyDict::new(py);
    kwargs.set_item("dtype", "float64")?;
    kwargs.set_item("order", "C")?;
    let converted = np
        .call_method("array", (&inferred,), Some(&kwargs))
        .map_err(cannot)?;
    let a = converted
        .extract::<PyReadonlyArrayDyn<'_, f64>>()
        .map_err(|_| {
            value_error(format!(
                "{name}: expected a float array of shape {expected}, got {}",
                type_name(obj)
            ))
        })?;
    Ok(a.as_array().to_owned())
}

/// The elements of an object array must be real numbers: numpy would cut a complex one
/// (`numpy.complex128`) to its real part with only a warning, and parse strings.
fn check_real_objects(a: &Bound<'_, PyAny>, name: &str) -> PyResult<()> {
    let numbers = a.py().import("numbers")?;
    let (complex, real) = (numbers.getattr("Complex")?, numbers.getattr("Real")?);
    for (i, item) in a.call_method0("ravel")?.try_iter()?.enumerate() {
        let item = item?;
        let text = item.is_instance_of::<PyString>() || item.is_instance_of::<PyBytes>();
        if text || (item.is_instance(&complex)? && !item.is_instance(&real)?) {
            return Err(value_error(format!(
                "{name}: expected real numbers, element {i} (flat index) is a {}",
                type_name(&item)
            )));
        }
    }
    Ok(())
}

/// Check an `[N, steps, 2]` array (`rows`: the N it must have, else N >= 1); returns (N, steps).
fn check_rank3(
    a: &ArrayD<f64>,
    name: &str,
    expected: &str,
    rows: Option<usize>,
    steps: usize,
    what_steps: &str,
) -> PyResult<(usize, usize)> {
    let shape = a.shape();
    if shape.len() != 3 {
        return Err(value_error(format!(
            "{name}: expected an array of shape {expected}, got rank {} with shape {}",
            shape.len(),
            shape_str(shape)
        )));
    }
    let (n, t, c) = (shape[0], shape[1], shape[2]);
    if let Some(rows) = rows {
        if n != rows {
            return Err(value_error(format!(
                "{name}: expected an array of shape {expected} (one row per agent of the \
                 {rows}-agent scene), got shape {}",
                shape_str(shape)
            )));
        }
    } else if n == 0 {
        return Err(value_error(format!(
            "{name}: expected an array of shape {expected} with at least one agent, got shape {}",
            shape_str(shape)
        )));
    }
    if t != steps {
        return Err(value_error(format!(
            "{name}: expected an array of shape {expected}: the model needs exactly \
             {what_steps}={steps} positions per agent, got shape {}",
            shape_str(shape)
        )));
    }
    if c != 2 {
        return Err(value_error(format!(
            "{name}: expected an array of shape {expected} (last axis: x, y), got shape {}",
            shape_str(shape)
        )));
    }
    Ok((n, t))
}

/// Rows of an `[N, T, 2]` array as paths; `allow_bad(n)` rows may hold non-finite values.
fn paths(
    a: &ArrayD<f64>,
    name: &str,
    n: usize,
    t: usize,
    allow_bad: impl Fn(usize) -> bool,
) -> PyResult<Vec<Path2>> {
    let mut out = Vec::with_capacity(n);
    for i in 0..n {
        let mut path = Vec::with_capacity(t);
        for s in 0..t {
            let p = [a[[i, s, 0]], a[[i, s, 1]]];
            let finite = p[0].is_finite() && p[1].is_finite();
            if !finite && !allow_bad(i) {
                return Err(value_error(format!(
                    "{name}: agent {i}, step {s} is not finite ({}, {}); NaN and inf are refused",
                    p[0], p[1]
                )));
            }
            path.push(p);
        }
        out.push(path);
    }
    Ok(out)
}

pub fn parse_histories(obj: &Bound<'_, PyAny>, hist_steps: usize) -> PyResult<Vec<Path2>> {
    parse_histories_of(obj, hist_steps, false)
}

/// `histories`, with `allow_empty` also `[0, hist_steps, 2]` (a scene nobody is in).
fn parse_histories_of(
    obj: &Bound<'_, PyAny>,
    hist_steps: usize,
    allow_empty: bool,
) -> PyResult<Vec<Path2>> {
    let expected = format!("[N, {hist_steps}, 2] (N agents, hist_steps={hist_steps}, x/y)");
    let a = float_array(obj, "histories", &expected)?;
    let rows = (allow_empty && a.ndim() == 3 && a.shape()[0] == 0).then_some(0);
    let (n, t) = check_rank3(&a, "histories", &expected, rows, hist_steps, "hist_steps")?;
    paths(&a, "histories", n, t, |_| false)
}

/// `rasterize`'s `histories`: `[N, T, 2]` with N, T >= 1 (any T), finite.
pub fn parse_raster_histories(obj: &Bound<'_, PyAny>) -> PyResult<Vec<Path2>> {
    let a = float_array(obj, "histories", "[N, T, 2]")?;
    let shape = a.shape();
    if shape.len() != 3 || shape[0] == 0 || shape[1] == 0 || shape[2] != 2 {
        return Err(value_error(format!(
            "histories: expected an array of shape [N, T, 2] with N, T >= 1, got shape {}",
            shape_str(shape)
        )));
    }
    paths(&a, "histories", shape[0], shape[1], |_| false)
}

/// A pixel count (`height`, `width`): None for `default`, else an integer >= 1.
pub fn parse_size(obj: Option<&Bound<'_, PyAny>>, name: &str, default: usize) -> PyResult<usize> {
    let Some(obj) = obj.filter(|o| !o.is_none()) else {
        return Ok(default);
    };
    if obj.is_instance_of::<pyo3::types::PyBool>()
        || (!obj.is_instance_of::<PyInt>() && obj.getattr("__index__").is_err())
    {
        return Err(PyTypeError::new_err(format!(
            "{name}: expected an integer number of pixels, got {}",
            type_name(obj)
        )));
    }
    match obj
        .extract::<u64>()
        .ok()
        .and_then(|v| usize::try_from(v).ok())
    {
        Some(v) if v >= 1 => Ok(v),
        _ => Err(value_error(format!(
            "{name}: expected an integer number of pixels >= 1, got {}",
            obj.repr()
                .map(|r| r.to_string())
                .unwrap_or_else(|_| type_name(obj))
        ))),
    }
}

/// `futures` `[N, fut_steps, 2]`; rows of `skip` agents are not checked (they get replaced).
pub fn parse_futures(
    obj: &Bound<'_, PyAny>,
    rows: usize,
    fut_steps: usize,
    skip: &[usize],
) -> PyResult<Vec<Path2>> {
    let expected = format!("[N={rows}, {fut_steps}, 2] (N agents, fut_steps={fut_steps}, x/y)");
    let a = float_array(obj, "futures", &expected)?;
    let (n, t) = check_rank3(&a, "futures", &expected, Some(rows), fut_steps, "fut_steps")?;
    paths(&a, "futures", n, t, |i| skip.contains(&i))
}

fn index(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<i64> {
    if obj.is_instance_of::<pyo3::types::PyBool>() {
        return Err(value_error(format!(
            "{name}: expected an integer agent index, got a bool"
        )));
    }
    obj.extract::<i64>().map_err(|_| {
        value_error(format!(
            "{name}: expected an integer agent index, got {}",
            obj.repr()
                .map(|r| r.to_string())
                .unwrap_or_else(|_| type_name(obj))
        ))
    })
}

pub fn parse_neighbors(
    obj: Option<&Bound<'_, PyAny>>,
    rows: usize,
) -> PyResult<Option<Vec<Vec<usize>>>> {
    let Some(obj) = obj else {
        return Ok(None);
    };
    let expected = format!("None or a list of N={rows} lists of agent indices (one per agent)");
    if obj.is_instance_of::<PyString>() || obj.is_instance_of::<PyBytes>() {
        return Err(value_error(format!(
            "neighbors: expected {expected}, got {}",
            type_name(obj)
        )));
    }
    let iter = obj.try_iter().map_err(|_| {
        value_error(format!(
            "neighbors: expected {expected}, got {}",
            type_name(obj)
        ))
    })?;
    let items: Vec<Bound<'_, PyAny>> = iter.collect::<PyResult<_>>()?;
    if items.len() != rows {
        return Err(value_error(format!(
            "neighbors: expected {expected}, got {} lists",
            items.len()
        )));
    }
    let mut lists = Vec::with_capacity(rows);
    let mut seen = vec![false; rows];
    for (a, item) in items.into_iter().enumerate() {
        let name = format!("neighbors[{a}]");
        if item.is_instance_of::<PyString>() || item.is_instance_of::<PyBytes>() {
            return Err(value_error(format!(
                "{name}: expected a list of agent indices, got {}",
                type_name(&item)
            )));
        }
        let inner = item.try_iter().map_err(|_| {
            value_error(format!(
                "{name}: expected a list of agent indices, got {}",
                type_name(&item)
            ))
        })?;
        let mut list = Vec::new();
        for m in inner {
            let m = index(&m?, &name)?;
            if m < 0 || m as u64 >= rows as u64 {
                return Err(value_error(format!(
                    "{name}: neighbour index {m} is out of range for a scene of {rows} agents \
                     (expected 0..={})",
                    rows - 1
                )));
            }
            let m = m as usize;
            if m == a {
                return Err(value_error(format!(
                    "{name}: agent {a} cannot be its own neighbour"
                )));
            }
            if seen[m] {
                return Err(value_error(format!("{name}: agent {m} is listed twice")));
            }
            seen[m] = true;
            list.push(m);
        }
        for &m in &list {
            seen[m] = false;
        }
        lists.push(list);
    }
    Ok(Some(lists))
}

pub fn parse_headings(obj: Option<&Bound<'_, PyAny>>, rows: usize) -> PyResult<Option<Vec<f64>>> {
    let Some(obj) = obj else {
        return Ok(None);
    };
    let expected = format!("[N={rows}] (radians, world frame)");
    let a = float_array(obj, "headings", &expected)?;
    if a.shape() != [rows] {
        return Err(value_error(format!(
            "headings: expected None or an array of shape {expected}, got shape {}",
            shape_str(a.shape())
        )));
    }
    let h: Vec<f64> = a.iter().copied().collect();
    if let Some(i) = h.iter().position(|v| !v.is_finite()) {
        return Err(value_error(format!(
            "headings: agent {i} heading is not finite ({})",
            h[i]
        )));
    }
    Ok(Some(h))
}

/// `given` `{agent_index: [fut_steps, 2]}`, sorted by agent.
pub fn parse_given(
    obj: Option<&Bound<'_, PyAny>>,
    rows: usize,
    fut_steps: usize,
    kind: Kind,
) -> PyResult<Vec<(usize, Path2)>> {
    let Some(obj) = obj else {
        return Ok(Vec::new());
    };
    let dict = obj.cast::<PyDict>().map_err(|_| {
        value_error(format!(
            "given: expected None or a dict {{agent_index: array [{fut_steps}, 2]}}, got {}",
            type_name(obj)
        ))
    })?;
    if dict.is_empty() {
        return Ok(Vec::new());
    }
    if kind != Kind::Interactive {
        return Err(value_error(format!(
            "given: plans (a hypothetical rollout) need rollout='interactive', got rollout='{}'",
            kind.name()
        )));
    }
    let mut out = Vec::with_capacity(dict.len());
    for (k, v) in dict.iter() {
        let n = index(&k, "given")?;
        if rows == 0 {
            return Err(value_error(format!(
                "given: agent index {n} is out of range: the scene has no agents"
            )));
        }
        if n < 0 || n as u64 >= rows as u64 {
            return Err(value_error(format!(
                "given: agent index {n} is out of range for a scene of {rows} agents (expected 0..={})",
                rows - 1
            )));
        }
        let name = format!("given[{n}]");
        let expected = format!("[{fut_steps}, 2] (fut_steps={fut_steps}, x/y)");
        let a = float_array(&v, &name, &expected)?;
        if a.shape() != [fut_steps, 2] {
            return Err(value_error(format!(
                "{name}: expected a plan of shape {expected}, got shape {}",
                shape_str(a.shape())
            )));
        }
        let mut path = Vec::with_capacity(fut_steps);
        for s in 0..fut_steps {
            let p = [a[[s, 0]], a[[s, 1]]];
            if !(p[0].is_finite() && p[1].is_finite()) {
                return Err(value_error(format!(
                    "{name}: step {s} is not finite ({}, {}); NaN and inf are refused",
                    p[0], p[1]
                )));
            }
            path.push(p);
        }
        out.push((n as usize, path));
    }
    out.sort_by_key(|(n, _)| *n);
    Ok(out)
}

/// Most attention edges (agent, neighbour) a scene may have: the core's limit (far above real
/// traffic scenes, low enough that the per-edge buffers cannot exhaust memory, which would
/// abort), checked here before any work so the error names the cause.
pub const MAX_EDGES: usize = mfp_core::model::MAX_EDGES;

/// Number of attention edges the scene will have under the model's policy, refused over
/// [`MAX_EDGES`].
fn check_edges(model: &Model, hist: &[Path2], neighbors: &Option<Vec<Vec<usize>>>) -> PyResult<()> {
    let n = hist.len();
    let edges = match neighbors {
        Some(lists) => lists.iter().map(Vec::len).sum(),
        None => match &model.config().neighbors {
            NeighborPolicy::None => 0,
            NeighborPolicy::All => n.saturating_mul(n.saturating_sub(1)),
            // The core's own search (a cell grid above 512 agents, not O(N²)) stops as soon
            // as the edge budget is passed; its only error here is that budget.
            policy @ NeighborPolicy::Radius { .. } => {
                let scene = Scene::new(hist.iter().map(|h| Agent::new(h)).collect());
                scene
                    .neighbor_lists(policy)
                    .map_or(usize::MAX, |l| l.edges())
            }
        },
    };
    if edges > MAX_EDGES {
        return Err(value_error(format!(
            "histories: a scene of {n} agents with {} neighbour edges under the model's neighbour \
             policy exceeds the limit of {MAX_EDGES} edges per scene; pass sparser `neighbors` lists",
            if edges == usize::MAX { "too many".to_string() } else { edges.to_string() }
        )));
    }
    Ok(())
}

pub fn build_scene(
    model: &Model,
    histories: &[Path2],
    neighbors: Option<Vec<Vec<usize>>>,
    headings: Option<Vec<f64>>,
) -> PyResult<Scene> {
    check_edges(model, histories, &neighbors)?;
    let agents = histories
        .iter()
        .enumerate()
        .map(|(i, h)| {
            let a = Agent::new(h);
            match &headings {
                Some(hs) => a.with_heading(hs[i]),
                None => a,
            }
        })
        .collect();
    let scene = Scene::new(agents);
    Ok(match neighbors {
        Some(lists) => scene.with_neighbors(lists),
        None => scene,
    })
}

/// `context` `[N, 3, H, W]` (uint8 or float, raw 0..255 values as the reference feeds) as
/// per-agent images; required by models with `use_context`, refused by the others.
pub fn parse_context(
    obj: Option<&Bound<'_, PyAny>>,
    model: &Model,
    rows: usize,
) -> PyResult<Option<Vec<ContextImage>>> {
    let c = model.config();
    let (h, w) = (c.context_height, c.context_width);
    let expected = format!("[N={rows}, 3, {h}, {w}] (uint8 or float, channels R, G, B)");
    let Some(obj) = obj else {
        // A scene without agents needs no crops (and `rasterize` makes none).
        if c.use_context && rows > 0 {
            return Err(value_error(format!(
                "context: model {:?} uses raster context (use_context): pass context=array of shape {expected}",
                model.name()
            )));
        }
        return Ok(None);
    };
    if !c.use_context {
        return Err(value_error(format!(
            "context: model {:?} has no raster context (use_context = false); pass context=None",
            model.name()
        )));
    }
    let (shape, data): (Vec<usize>, Vec<f32>) = if let Some(a) = readable_in_place::<u8>(obj) {
        let a = a.as_array();
        (
            a.shape().to_vec(),
            a.iter().map(|&v| f32::from(v)).collect(),
        )
    } else if let Some(a) = readable_in_place::<f32>(obj) {
        let a = a.as_array();
        (a.shape().to_vec(), a.iter().copied().collect())
    } else {
        let a = float_array(obj, "context", &expected)?;
        (a.shape().to_vec(), a.iter().map(|&v| v as f32).collect())
    };
    if shape != [rows, 3, h, w] {
        return Err(value_error(format!(
            "context: expected an array of shape {expected}, got shape {}",
            shape_str(&shape)
        )));
    }
    let per = 3 * h * w;
    if let Some(i) = data.iter().position(|v| !v.is_finite()) {
        return Err(value_error(format!(
            "context: agent {} holds a non-finite value; NaN and inf are refused",
            i / per
        )));
    }
    // Rows of a C-order iteration are the agents' [3, H, W] blocks.
    data.chunks_exact(per)
        .map(|d| ContextImage::new(h, w, d.to_vec()).map_err(|e| value_error(e.to_string())))
        .collect::<PyResult<Vec<_>>>()
        .map(Some)
}

/// One validated prediction request.
pub struct Job {
    pub scene: Scene,
    pub given: Vec<(usize, Path2)>,
    pub kind: Kind,
}

impl Job {
    pub fn parse(
        model: &Model,
        histories: &Bound<'_, PyAny>,
        neighbors: Option<&Bound<'_, PyAny>>,
        headings: Option<&Bound<'_, PyAny>>,
        given: Option<&Bound<'_, PyAny>>,
        kind: Kind,
    ) -> PyResult<Job> {
        Self::parse_of(model, histories, neighbors, headings, given, kind, false)
    }

    /// As [`Job::parse`], for `predict`: a scene without agents is valid (its prediction is
    /// empty), so that live loops need no special case.
    pub fn parse_prediction(
        model: &Model,
        histories: &Bound<'_, PyAny>,
        neighbors: Option<&Bound<'_, PyAny>>,
        headings: Option<&Bound<'_, PyAny>>,
        given: Option<&Bound<'_, PyAny>>,
        kind: Kind,
    ) -> PyResult<Job> {
        Self::parse_of(model, histories, neighbors, headings, given, kind, true)
    }

    fn parse_of(
        model: &Model,
        histories: &Bound<'_, PyAny>,
        neighbors: Option<&Bound<'_, PyAny>>,
        headings: Option<&Bound<'_, PyAny>>,
        given: Option<&Bound<'_, PyAny>>,
        kind: Kind,
        allow_empty: bool,
    ) -> PyResult<Job> {
        let hist = parse_histories_of(histories, model.hist_steps(), allow_empty)?;
        let rows = hist.len();
        let neighbors = parse_neighbors(neighbors, rows)?;
        let headings = parse_headings(headings, rows)?;
        let given = parse_given(given, rows, model.fut_steps(), kind)?;
        Ok(Job {
            scene: build_scene(model, &hist, neighbors, headings)?,
            given,
            kind,
        })
    }

    /// Attach the `context` argument (see [`parse_context`]).
    pub fn with_context(
        mut self,
        model: &Model,
        context: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Job> {
        if let Some(c) = parse_context(context, model, self.scene.len())? {
            self.scene = std::mem::take(&mut self.scene).with_contexts(c);
        }
        Ok(self)
    }

    /// Predict; `sequential` keeps all work on the calling thread.
    pub fn run(&self, model: &Model, sequential: bool) -> Result<Prediction, MfpError> {
        let rollout = match self.kind {
            Kind::Independent => Rollout::Independent,
            Kind::Interactive if self.given.is_empty() => Rollout::Interactive,
            Kind::Interactive => Rollout::Hypothetical(&self.given),
        };
        let mut out = Prediction::default();
        let local = if sequential { &SEQUENTIAL } else { &WORKSPACE };
        local.with(|ws| match ws.try_borrow_mut() {
            Ok(mut ws) => model.predict_into(&mut ws, &self.scene, rollout, &mut out),
            // Re-entered on this thread (rayon work stealing inside a prediction): fresh buffers.
            Err(_) => model.predict_into(&mut Workspace::default(), &self.scene, rollout, &mut out),
        })?;
        Ok(out)
    }
}

/// A core error about the inputs (validation above should have caught it first) as a
/// `ValueError` naming the argument.
pub fn input_error(e: MfpError) -> PyErr {
    let msg = match &e {
        MfpError::EmptyScene => "histories: the scene has no agents".to_string(),
        MfpError::Agent { .. } => format!("histories: {e}"),
        MfpError::Neighbor { .. } => format!("neighbors: {e}"),
        _ => e.to_string(),
    };
    value_error(msg)
}

/// Prefix a `ValueError`'s message (the original becomes its cause); other errors pass.
pub fn prefixed(py: Python<'_>, e: PyErr, prefix: &str) -> PyErr {
    if !e.is_instance_of::<PyValueError>(py) {
        return e;
    }
    let msg = e.value(py).str().map(|s| s.to_string()).unwrap_or_default();
    let out = value_error(format!("{prefix}: {msg}"));
    out.set_cause(py, Some(e));
    out
}
