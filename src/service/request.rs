//! Request validation: wire grids, poses and options into checked core values. Every check runs
//! before any planning work, and every error names the field it is about.

use super::ServiceError;
use super::api::{CellData, GridIn, Point, Pose};
use crate::map::image_codec::{ImageConvention, decode_image_bytes, image_header};
use crate::map::ros::{Thresholds, from_ros_int8};
use crate::map::{Cell, OccupancyGrid, Pos};
use base64::Engine;

/// Limits checked before any work.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RequestLimits {
    pub max_cells: u64,
    pub max_predictions: u32,
}

fn invalid(field: &str, msg: impl Into<String>) -> ServiceError {
    ServiceError::invalid(field, msg)
}

fn thresholds(g: &GridIn, field: &str) -> Result<Thresholds, ServiceError> {
    let d = Thresholds::default();
    let pick = |v: Option<i32>, def: i8, name: &str| -> Result<i8, ServiceError> {
        match v {
            None | Some(0) => Ok(def),
            Some(v) if (1..=100).contains(&v) => Ok(v as i8),
            Some(v) => Err(invalid(
                &format!("{field}.{name}"),
                format!("must be in 1..=100 (0 = default), got {v}"),
            )),
        }
    };
    let free = pick(g.free_threshold, d.free_max, "free_threshold")?;
    let occ = pick(g.occupied_threshold, d.occupied_min, "occupied_threshold")?;
    Thresholds::new(free, occ)
        .map_err(|e| invalid(&format!("{field}.free_threshold"), e.to_string()))
}

/// Checks and decodes a client grid. `field` is the request field ("grid", "map").
pub fn grid(
    g: &GridIn,
    field: &str,
    limits: &RequestLimits,
) -> Result<OccupancyGrid, ServiceError> {
    let res = g.resolution;
    crate::map::check_resolution(res)
        .map_err(|e| invalid(&format!("{field}.resolution"), e.to_string()))?;
    if !g.origin.x.is_finite() || !g.origin.y.is_finite() {
        return Err(invalid(&format!("{field}.origin"), "must be finite"));
    }
    let cells = (g.width as u64) * (g.height as u64);
    if cells > limits.max_cells {
        return Err(invalid(
            &format!("{field}.width"),
            format!(
                "grid {}x{} has {cells} cells, more than this server's limit of {}",
                g.width, g.height, limits.max_cells
            ),
        ));
    }
    let th = thresholds(g, field)?;
    let origin = [g.origin.x, g.origin.y];
    // Borrow the cells (they can be millions); only base64 and JSON values need a new buffer.
    let decoded;
    let data = match (&g.cells, &g.png_base64) {
        (Some(c), _) => c,
        (None, Some(_)) if g.data.is_some() => {
            return Err(invalid(
                &format!("{field}.data"),
                "send the cells as data or as png_base64, not both",
            ));
        }
        (None, Some(b64)) => {
            decoded = CellData::Png(
                base64::engine::general_purpose::STANDARD
                    .decode(b64.as_bytes())
                    .map_err(|e| {
                        invalid(&format!("{field}.png_base64"), format!("not base64: {e}"))
                    })?,
            );
            &decoded
        }
        (None, None) => {
            decoded = g.data.clone().map_or(CellData::Missing, CellData::Values);
            &decoded
        }
    };
    match data {
        CellData::Missing => Err(invalid(
            &format!("{field}.data"),
            "the grid has no cells: send data (int8 values) or png",
        )),
        CellData::Int8(v) => {
            check_dims(g, v.len(), field)?;
            if let Some(i) = v.iter().position(|&x| x != -1 && !(0..=100).contains(&x)) {
                return Err(invalid(
                    &format!("{field}.data[{i}]"),
                    format!("value {} is not -1 (unknown) or 0..=100", v[i]),
                ));
            }
            from_ros_int8(g.width as usize, g.height as usize, res, origin, v, th)
                .map_err(|e| invalid(&format!("{field}.data"), e.to_string()))
        }
        CellData::Values(v) => {
            check_dims(g, v.len(), field)?;
            let mut bytes = Vec::with_capacity(v.len());
            for (i, &x) in v.iter().enumerate() {
                if x != -1 && !(0..=100).contains(&x) {
                    return Err(invalid(
                        &format!("{field}.data[{i}]"),
                        format!("value {x} is not -1 (unknown) or 0..=100"),
                    ));
                }
                bytes.push(x as i8);
            }
            from_ros_int8(g.width as usize, g.height as usize, res, origin, &bytes, th)
                .map_err(|e| invalid(&format!("{field}.data"), e.to_string()))
        }
        CellData::Png(bytes) => {
            let f = format!("{field}.png");
            // Size and format from the header first: a few hundred kB of PNG can decode to
            // gigabytes, so nothing is decoded before the size is known to be within the limit.
            let (format, w, h) = image_header(bytes, &f).map_err(|e| invalid(&f, e.to_string()))?;
            if format != image::ImageFormat::Png {
                return Err(invalid(
                    &f,
                    format!(
                        "the image is {}, not a PNG",
                        format.extensions_str()[0].to_uppercase()
                    ),
                ));
            }
            if (w as u64) * (h as u64) > limits.max_cells {
                return Err(invalid(
                    &f,
                    format!(
                        "the PNG has {} cells, more than this server's limit of {}",
                        w as u64 * h as u64,
                        limits.max_cells
                    ),
                ));
            }
            if (g.width != 0 && g.width != w) || (g.height != 0 && g.height != h) {
                return Err(invalid(
                    &format!("{field}.width"),
                    format!("{}x{} given but the PNG is {w}x{h}", g.width, g.height),
                ));
            }
            let decoded = decode_image_bytes(bytes, ImageConvention::Belief, res, &f)
                .map_err(|e| invalid(&f, e.to_string()))?;
            let mut grid = decoded.grid;
            grid.set_origin(origin);
            Ok(grid)
        }
    }
}

fn check_dims(g: &GridIn, n: usize, field: &str) -> Result<(), ServiceError> {
    if g.width == 0 || g.height == 0 {
        return Err(invalid(
            &format!("{field}.width"),
            format!(
                "width and height must be >= 1, got {}x{}",
                g.width, g.height
            ),
        ));
    }
    let want = g.width as u64 * g.height as u64;
    if n as u64 != want {
        return Err(invalid(
            &format!("{field}.data"),
            format!(
                "has {n} cells but width x height = {} x {} = {want}",
                g.width, g.height
            ),
        ));
    }
    Ok(())
}

/// Whether a navigation request's pose is within its `goal_tolerance` of the goal (always false
/// at 0, the default: then only the goal's cell counts, as the planners decide). The tolerance
/// must be finite and >= 0, and 0 for exploration, which has no goal.
pub fn within_goal_tolerance(
    req: &super::api::PlanRequest,
    task: crate::plan::Task,
) -> Result<bool, ServiceError> {
    let t = req.goal_tolerance;
    if !t.is_finite() || t < 0.0 {
        return Err(invalid(
            "goal_tolerance",
            format!("must be a finite number of metres >= 0, got {t}"),
        ));
    }
    if t == 0.0 {
        return Ok(false);
    }
    match (task, req.goal) {
        (crate::plan::Task::Navigate, Some(g)) => {
            Ok((req.pose.x - g.x).hypot(req.pose.y - g.y) <= t)
        }
        _ => Err(invalid(
            "goal_tolerance",
            "exploration has no goal: leave goal_tolerance at 0",
        )),
    }
}

/// The radius, in cells of `grid`, by which a request's `robot_radius` grows known obstacles:
/// `None` for 0 (a point robot). A cell is grown when its centre lies within the radius plus half
/// a cell of an occupied cell's centre, so that a robot centred in a cell left free keeps about
/// `robot_radius` from the occupied cell's edge (diagonally up to 0.21 cell less). It must be
/// finite and >= 0.
pub fn robot_radius_cells(
    req: &super::api::PlanRequest,
    grid: &OccupancyGrid,
) -> Result<Option<f64>, ServiceError> {
    let r = req.robot_radius;
    if !r.is_finite() || r < 0.0 {
        return Err(invalid(
            "robot_radius",
            format!("must be a finite number of metres >= 0, got {r}"),
        ));
    }
    Ok((r > 0.0).then(|| r / grid.resolution() + 0.5))
}

/// The cell of a world position, checked to be finite and inside the grid.
pub fn point_cell(grid: &OccupancyGrid, p: Point, field: &str) -> Result<Pos, ServiceError> {
    if !p.x.is_finite() || !p.y.is_finite() {
        return Err(invalid(
            field,
            format!("must be finite, got ({}, {})", p.x, p.y),
        ));
    }
    grid.world_to_cell([p.x, p.y])
        .filter(|c| grid.contains(*c))
        .ok_or_else(|| {
            let o = grid.origin();
            let r = grid.resolution();
            invalid(
                field,
                format!(
                    "({}, {}) is outside the map, which spans x {}..{} and y {}..{} m",
                    p.x,
                    p.y,
                    o[0],
                    o[0] + grid.width() as f64 * r,
                    o[1],
                    o[1] + grid.height() as f64 * r
                ),
            )
        })
}

/// The robot's cell: finite, inside the map, and not in an obstacle.
pub fn robot_cell(grid: &OccupancyGrid, pose: Pose) -> Result<Pos, ServiceError> {
    if !pose.yaw.is_finite() {
        return Err(invalid(
            "pose.yaw",
            format!("must be finite, got {}", pose.yaw),
        ));
    }
    let c = point_cell(
        grid,
        Point {
            x: pose.x,
            y: pose.y,
        },
        "pose",
    )?;
    match grid.at(c) {
        Cell::Occupied => Err(invalid(
            "pose",
            format!(
                "the robot at ({}, {}) is in an occupied cell ({}, {}) (ROBOT_IN_OBSTACLE)",
                pose.x, pose.y, c.x, c.y
            ),
        )),
        Cell::Unknown => Err(invalid(
            "pose",
            format!(
                "the robot at ({}, {}) is in an unknown cell ({}, {}); the cell under the robot must be known free",
                pose.x, pose.y, c.x, c.y
            ),
        )),
        Cell::Free => Ok(c),
    }
}

/// The goal's cell: finite, inside the map, not known occupied.
pub fn goal_cell(grid: &OccupancyGrid, goal: Point) -> Result<Pos, ServiceError> {
    let c = point_cell(grid, goal, "goal")?;
    if grid.at(c) == Cell::Occupied {
        return Err(invalid(
            "goal",
            format!(
                "({}, {}) is in an occupied cell ({}, {})",
                goal.x, goal.y, c.x, c.y
            ),
        ));
    }
    Ok(c)
}

/// The number of predictions, checked against the limit.
pub fn n_predictions(n: u32, limits: &RequestLimits) -> Result<usize, ServiceError> {
    let max = limits
        .max_predictions
        .min(crate::predict::Z_VECTORS.len() as u32);
    if n > max {
        return Err(invalid(
            "n_predictions",
            format!("{n} predictions asked for; at most {max} (|Z| = 1, 4 or 7 in the paper)"),
        ));
    }
    Ok(n as usize)
}

#[cfg(test)]
mod tests {
    use super::*;

    const L: RequestLimits = RequestLimits {
        max_cells: 10_000,
        max_predictions: 7,
    };

    fn g(w: u32, h: u32, data: Vec<i64>) -> GridIn {
        GridIn {
            width: w,
            height: h,
            resolution: 0.4,
            origin: Point::default(),
            data: Some(data),
            png_base64: None,
            occupied_threshold: None,
            free_threshold: None,
            cells: None,
        }
    }

    fn field(e: ServiceError) -> String {
        match e {
            ServiceError::Invalid { field, .. } => field,
            other => panic!("expected a validation error, got {other:?}"),
        }
    }

    #[test]
    fn grids_are_checked_field_by_field() {
        assert_eq!(
            field(grid(&g(3, 3, vec![0; 8]), "grid", &L).unwrap_err()),
            "grid.data"
        );
        assert_eq!(
            field(grid(&g(0, 3, vec![]), "grid", &L).unwrap_err()),
            "grid.width"
        );
        assert_eq!(
            field(grid(&g(200, 200, vec![0; 40000]), "grid", &L).unwrap_err()),
            "grid.width"
        );
        assert_eq!(
            field(grid(&g(2, 1, vec![0, 101]), "grid", &L).unwrap_err()),
            "grid.data[1]"
        );
        let mut bad = g(1, 1, vec![0]);
        bad.resolution = 0.0;
        assert_eq!(
            field(grid(&bad, "grid", &L).unwrap_err()),
            "grid.resolution"
        );
        bad.resolution = f64::NAN;
        assert_eq!(
            field(grid(&bad, "grid", &L).unwrap_err()),
            "grid.resolution"
        );
        let ok = grid(&g(2, 2, vec![0, 100, -1, 50]), "grid", &L).unwrap();
        assert_eq!(
            ok.cells(),
            &[Cell::Free, Cell::Occupied, Cell::Unknown, Cell::Unknown]
        );
    }

    #[test]
    fn poses_are_checked() {
        let gr = grid(&g(2, 2, vec![0, 100, -1, 0]), "grid", &L).unwrap();
        let p = |x, y| Pose { x, y, yaw: 0.0 };
        assert_eq!(robot_cell(&gr, p(0.2, 0.2)).unwrap(), Pos::new(0, 0));
        assert_eq!(field(robot_cell(&gr, p(0.6, 0.2)).unwrap_err()), "pose");
        assert_eq!(field(robot_cell(&gr, p(0.2, 0.6)).unwrap_err()), "pose");
        assert_eq!(field(robot_cell(&gr, p(5.0, 0.2)).unwrap_err()), "pose");
        assert_eq!(
            field(robot_cell(&gr, p(f64::NAN, 0.2)).unwrap_err()),
            "pose"
        );
        assert_eq!(
            field(robot_cell(&gr, p(f64::INFINITY, 0.2)).unwrap_err()),
            "pose"
        );
        assert_eq!(field(n_predictions(8, &L).unwrap_err()), "n_predictions");
    }
}
