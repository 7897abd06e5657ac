//! `nav_msgs/OccupancyGrid` int8 arrays: row-major, row 0 = lowest y (the same layout as
//! [`OccupancyGrid`], so no flip), values 0..=100 = occupancy probability in percent, −1 = unknown.

use crate::map::{Cell, MapError, OccupancyGrid};

/// How ROS occupancy percentages map to cell states: `0..=free_max` free,
/// `occupied_min..=100` occupied, values in between (and −1) unknown.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Thresholds {
    /// Largest percentage still counted as free (0..=100).
    pub free_max: i8,
    /// Smallest percentage counted as occupied (0..=100, greater than `free_max`).
    pub occupied_min: i8,
}

impl Default for Thresholds {
    /// `free_max` 19, `occupied_min` 65 (map_server's `free_thresh` 0.196 and `occupied_thresh` 0.65).
    fn default() -> Self {
        Thresholds {
            free_max: 19,
            occupied_min: 65,
        }
    }
}

impl Thresholds {
    /// Validated thresholds: both in 0..=100 and `free_max < occupied_min`.
    pub fn new(free_max: i8, occupied_min: i8) -> Result<Self, MapError> {
        let t = Thresholds {
            free_max,
            occupied_min,
        };
        t.validate()?;
        Ok(t)
    }

    /// Checks the invariants of [`Thresholds::new`] (the fields are public, so a value may be built
    /// without them).
    pub fn validate(&self) -> Result<(), MapError> {
        if !(0..=100).contains(&self.free_max) {
            return Err(MapError::Threshold(format!(
                "free_max must be in 0..=100 (got {})",
                self.free_max
            )));
        }
        if !(0..=100).contains(&self.occupied_min) {
            return Err(MapError::Threshold(format!(
                "occupied_min must be in 0..=100 (got {})",
                self.occupied_min
            )));
        }
        if self.free_max >= self.occupied_min {
            return Err(MapError::Threshold(format!(
                "free_max ({}) must be less than occupied_min ({})",
                self.free_max, self.occupied_min
            )));
        }
        Ok(())
    }

    /// The cell state of a ROS value; `None` for values that are neither −1 nor 0..=100.
    pub fn classify(&self, v: i8) -> Option<Cell> {
        match v {
            -1 => Some(Cell::Unknown),
            v if !(0..=100).contains(&v) => None,
            v if v <= self.free_max => Some(Cell::Free),
            v if v >= self.occupied_min => Some(Cell::Occupied),
            _ => Some(Cell::Unknown),
        }
    }
}

/// A grid from a `nav_msgs/OccupancyGrid` data array (row-major, row 0 = lowest y, no flip).
pub fn from_ros_int8(
    width: usize,
    height: usize,
    resolution: f64,
    origin: [f64; 2],
    data: &[i8],
    th: Thresholds,
) -> Result<OccupancyGrid, MapError> {
    th.validate()?;
    if width == 0 || height == 0 {
        return Err(MapError::BadDimensions { width, height });
    }
    if Some(data.len()) != width.checked_mul(height) {
        return Err(MapError::CellCount {
            got: data.len(),
            width,
            height,
        });
    }
    let cells = data
        .iter()
        .enumerate()
        .map(|(i, &v)| {
            th.classify(v).ok_or_else(|| {
                MapError::Invalid(format!(
                    "ROS occupancy value {v} at index {i} (x {}, y {}) is not -1 or 0..=100",
                    i % width,
                    i / width
                ))
            })
        })
        .collect::<Result<Vec<Cell>, MapError>>()?;
    OccupancyGrid::from_cells(width, height, resolution, origin, cells)
}

/// The `nav_msgs/OccupancyGrid` data array of a grid: Free 0, Occupied 100, Unknown −1.
pub fn to_ros_int8(grid: &OccupancyGrid) -> Vec<i8> {
    grid.cells()
        .iter()
        .map(|c| match c {
            Cell::Free => 0,
            Cell::Occupied => 100,
            Cell::Unknown => -1,
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map::Pos;

    fn sample_grid() -> OccupancyGrid {
        let cells = vec![
            Cell::Free,
            Cell::Occupied,
            Cell::Unknown,
            Cell::Free,
            Cell::Unknown,
            Cell::Occupied,
        ];
        OccupancyGrid::from_cells(3, 2, 0.05, [-1.5, 2.25], cells).unwrap()
    }

    #[test]
    fn round_trip() {
        let g = sample_grid();
        let data = to_ros_int8(&g);
        assert_eq!(data, vec![0, 100, -1, 0, -1, 100]);
        let back = from_ros_int8(3, 2, 0.05, [-1.5, 2.25], &data, Thresholds::default()).unwrap();
        assert_eq!(back, g);
        // Row 0 is the lowest y, as in our grid: no flip.
        assert_eq!(back.get(Pos::new(1, 0)), Some(Cell::Occupied));
        assert_eq!(back.get(Pos::new(2, 1)), Some(Cell::Occupied));
    }

    #[test]
    fn default_thresholds_classify() {
        let th = Thresholds::default();
        assert_eq!(th, Thresholds::new(19, 65).unwrap());
        let data: Vec<i8> = vec![-1, 0, 19, 20, 64, 65, 100, 50];
        let g = from_ros_int8(8, 1, 1.0, [0.0, 0.0], &data, th).unwrap();
        use Cell::*;
        assert_eq!(
            g.cells(),
            &[
                Unknown, Free, Free, Unknown, Unknown, Occupied, Occupied, Unknown
            ]
        );
    }

    #[test]
    fn custom_thresholds() {
        let th = Thresholds::new(0, 1).unwrap();
        let g = from_ros_int8(3, 1, 1.0, [0.0, 0.0], &[0, 1, 100], th).unwrap();
        assert_eq!(g.cells(), &[Cell::Free, Cell::Occupied, Cell::Occupied]);
        let th = Thresholds::new(49, 51).unwrap();
        let g = from_ros_int8(3, 1, 1.0, [0.0, 0.0], &[49, 50, 51], th).unwrap();
        assert_eq!(g.cells(), &[Cell::Free, Cell::Unknown, Cell::Occupied]);
    }

    #[test]
    fn invalid_thresholds() {
        assert!(matches!(
            Thresholds::new(-1, 65),
            Err(MapError::Threshold(_))
        ));
        assert!(matches!(
            Thresholds::new(19, 101),
            Err(MapError::Threshold(_))
        ));
        assert!(matches!(
            Thresholds::new(65, 65),
            Err(MapError::Threshold(_))
        ));
        assert!(matches!(
            Thresholds::new(70, 60),
            Err(MapError::Threshold(_))
        ));
        let bad = Thresholds {
            free_max: 80,
            occupied_min: 20,
        };
        assert!(matches!(
            from_ros_int8(1, 1, 1.0, [0.0, 0.0], &[0], bad),
            Err(MapError::Threshold(_))
        ));
    }

    #[test]
    fn wrong_length() {
        let th = Thresholds::default();
        assert!(matches!(
            from_ros_int8(3, 2, 1.0, [0.0, 0.0], &[0; 5], th),
            Err(MapError::CellCount { got: 5, .. })
        ));
        assert!(matches!(
            from_ros_int8(3, 2, 1.0, [0.0, 0.0], &[0; 7], th),
            Err(MapError::CellCount { got: 7, .. })
        ));
        assert!(matches!(
            from_ros_int8(0, 2, 1.0, [0.0, 0.0], &[], th),
            Err(MapError::BadDimensions { .. })
        ));
        assert!(matches!(
            from_ros_int8(usize::MAX, 2, 1.0, [0.0, 0.0], &[0; 4], th),
            Err(MapError::CellCount { .. })
        ));
    }

    #[test]
    fn bad_values_name_index_and_value() {
        let th = Thresholds::default();
        for bad in [-2i8, -128, 101, 127] {
            let data = vec![0, 0, 0, bad];
            match from_ros_int8(2, 2, 1.0, [0.0, 0.0], &data, th) {
                Err(MapError::Invalid(msg)) => {
                    assert!(msg.contains(&bad.to_string()), "{msg}");
                    assert!(msg.contains("index 3"), "{msg}");
                }
                other => panic!("expected Invalid, got {other:?}"),
            }
        }
    }

    #[test]
    fn bad_placement_is_rejected() {
        let th = Thresholds::default();
        assert!(matches!(
            from_ros_int8(1, 1, 0.0, [0.0, 0.0], &[0], th),
            Err(MapError::BadResolution(_))
        ));
        assert!(matches!(
            from_ros_int8(1, 1, 1.0, [f64::NAN, 0.0], &[0], th),
            Err(MapError::BadOrigin(_))
        ));
    }
}
