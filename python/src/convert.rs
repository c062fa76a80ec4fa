//! Conversions between NumPy arrays and the crate's types, with the checks that turn bad input
//! into Python exceptions carrying the reason.

use numpy::ndarray::{Array2, Array3, ArrayView2, Ix2};
use numpy::{PyArray2, PyArray3, PyArrayMethods, PyReadonlyArrayDyn};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use watchmove::env::StateError;
use watchmove::render::{render_rgb, Scene};
use watchmove::{Pose, Rect, Scenario, State, ACTIONS_PER_OBJECT, OBS_PER_OBJECT};

/// A state from an `(N, 3)` array of `[x, y, angle]` rows, or `(N, 2)` of `[x, y]` (angle 0).
pub fn state_from_array(array: &PyReadonlyArrayDyn<'_, f64>, objects: usize) -> PyResult<State> {
    let view = array.as_array();
    let shape = view.shape();
    if shape.len() != 2 || shape[0] != objects || !(shape[1] == 2 || shape[1] == 3) {
        return Err(PyValueError::new_err(format!(
            "a state has shape ({objects}, 3) — x, y, angle per object — or ({objects}, 2); \
             got an array of shape {shape:?}"
        )));
    }
    Ok(state_of_rows(view.into_dimensionality::<Ix2>().map_err(
        |e| PyValueError::new_err(format!("a state: {e}")),
    )?))
}

/// A batch of states copied out of a `(B, N, 3)` (or `(B, N, 2)`) array, so that it can be read
/// without the GIL (while Python code may write to the array).
pub struct Batch {
    values: Vec<f64>,
    objects: usize,
    columns: usize,
}

impl Batch {
    /// The states, one per row of the batch.
    pub fn states(&self) -> Vec<State> {
        let per_state = self.objects * self.columns;
        self.values
            .chunks_exact(per_state.max(1))
            .map(|state| {
                let poses = state
                    .chunks_exact(self.columns)
                    .map(|row| {
                        Pose::new(row[0], row[1], if self.columns == 3 { row[2] } else { 0.0 })
                    })
                    .collect();
                State::new(poses)
            })
            .collect()
    }
}

/// The batch of states of a `(B, N, 3)` (or `(B, N, 2)`) array, copied.
pub fn batch_of(array: &PyReadonlyArrayDyn<'_, f64>, objects: usize) -> PyResult<Batch> {
    let view = array.as_array();
    let shape = view.shape();
    if shape.len() != 3 || shape[1] != objects || !(shape[2] == 2 || shape[2] == 3) {
        return Err(PyValueError::new_err(format!(
            "states have shape (B, {objects}, 3) — a batch of B states, x, y, angle per object — \
             or (B, {objects}, 2); got an array of shape {shape:?}"
        )));
    }
    Ok(Batch {
        values: view.iter().copied().collect(),
        objects,
        columns: shape[2],
    })
}

/// A state from `[x, y, angle]` or `[x, y]` rows (checked by the caller).
fn state_of_rows(rows: ArrayView2<'_, f64>) -> State {
    let poses = rows
        .rows()
        .into_iter()
        .map(|row| Pose::new(row[0], row[1], if row.len() == 3 { row[2] } else { 0.0 }))
        .collect();
    State::new(poses)
}

/// The `(N, 3)` array of `[x, y, angle]` rows of a state.
pub fn state_to_array<'py>(py: Python<'py>, state: &State) -> Bound<'py, PyArray2<f64>> {
    let flat: Vec<f64> = state
        .poses
        .iter()
        .flat_map(|p| [p.x, p.y, p.angle])
        .collect();
    let array = Array2::from_shape_vec((state.len(), 3), flat).unwrap_or_default();
    PyArray2::from_owned_array(py, array)
}

/// The `(T, N, 3)` array of a sequence of states of N objects each.
pub fn states_to_array<'py>(
    py: Python<'py>,
    states: &[State],
    objects: usize,
) -> PyResult<Bound<'py, PyArray3<f64>>> {
    let flat: Vec<f64> = states
        .iter()
        .flat_map(|s| s.poses.iter().flat_map(|p| [p.x, p.y, p.angle]))
        .collect();
    let array = Array3::from_shape_vec((states.len(), objects, 3), flat)
        .map_err(|e| PyValueError::new_err(format!("states: {e}")))?;
    Ok(PyArray3::from_owned_array(py, array))
}

/// The state error as a Python `ValueError`.
pub fn state_error(error: StateError) -> PyErr {
    PyValueError::new_err(error.to_string())
}

/// A flat action from a Python integer, or a `ValueError` naming the action space.
pub fn flat_action(action: i64, objects: usize) -> PyResult<usize> {
    let size = objects * ACTIONS_PER_OBJECT;
    usize::try_from(action)
        .ok()
        .filter(|&a| a < size)
        .ok_or_else(|| {
            PyValueError::new_err(format!(
                "action {action} is out of range: the action space is 0..{size} \
                 (object * {ACTIONS_PER_OBJECT} + move)"
            ))
        })
}

/// A new `(N, 13)` float32 array filled by `write` (the observation of one environment), so
/// that a step allocates nothing but the array it returns.
pub fn observation_array<'py>(
    py: Python<'py>,
    objects: usize,
    write: impl FnOnce(&mut [f32]) -> PyResult<()>,
) -> PyResult<Bound<'py, PyArray2<f32>>> {
    // SAFETY: the array is created here, uninitialised but zeroed below before anything reads
    // it, and no other reference to it exists until it is returned.
    let array = unsafe { PyArray2::<f32>::new(py, [objects, OBS_PER_OBJECT], false) };
    // SAFETY: as above, this is the only view of the new array's data.
    let slice = unsafe { array.as_slice_mut() }
        .map_err(|e| PyValueError::new_err(format!("observation buffer: {e}")))?;
    slice.fill(0.0);
    write(slice)?;
    Ok(array)
}

/// The observation space's bounds, `(low, high)`, each `(N, 13)`: x and y inside the walls, the
/// (unwrapped) angle any finite float32, the one-hot features in [0, 1].
pub fn observation_bounds(scenario: &Scenario) -> (Array2<f32>, Array2<f32>) {
    let walls = scenario.world.walls;
    let objects = scenario.objects.len();
    let mut low = Array2::<f32>::zeros((objects, OBS_PER_OBJECT));
    let mut high = Array2::<f32>::ones((objects, OBS_PER_OBJECT));
    for (mut lo, mut hi) in low.rows_mut().into_iter().zip(high.rows_mut()) {
        lo[0] = walls.x_min as f32;
        hi[0] = walls.x_max as f32;
        lo[1] = walls.y_min as f32;
        hi[1] = walls.y_max as f32;
        lo[2] = f32::MIN;
        hi[2] = f32::MAX;
    }
    (low, high)
}

/// An `(H, W, 3)` uint8 picture of `state`, exactly what the CLI's PNGs show (`gem show`
/// captions its pictures `"<task> <layout>"`).
pub fn render_array<'py>(
    py: Python<'py>,
    scenario: &Scenario,
    state: &State,
    width: u32,
    caption: Option<String>,
) -> PyResult<Bound<'py, PyArray3<u8>>> {
    let mut scene = Scene::new(&scenario.objects, &scenario.world, state);
    scene.caption = caption;
    render_scene(py, &scene, width)
}

/// An `(H, W, 3)` uint8 picture of `scene`, `width` pixels wide.
pub fn render_scene<'py>(
    py: Python<'py>,
    scene: &Scene<'_>,
    width: u32,
) -> PyResult<Bound<'py, PyArray3<u8>>> {
    let image = render_rgb(scene, width).map_err(|e| PyValueError::new_err(e.to_string()))?;
    let shape = (image.height as usize, image.width as usize, 3);
    let array = Array3::from_shape_vec(shape, image.pixels)
        .map_err(|e| PyValueError::new_err(format!("render: {e}")))?;
    Ok(PyArray3::from_owned_array(py, array))
}

/// A rectangle as the tuple `(x_min, y_min, x_max, y_max)`.
pub fn rect(r: Rect) -> (f64, f64, f64, f64) {
    (r.x_min, r.y_min, r.x_max, r.y_max)
}
