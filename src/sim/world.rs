//! A simulated world: the ground-truth map, where the robot starts, an optional navigation goal, and
//! which layout family it belongs to.

use crate::map::{Cell, OccupancyGrid, Pos};
use serde::{Deserialize, Serialize};

/// Layout families of the procedural worlds (the conditioning classes of the layout predictor).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, PartialOrd, Ord)]
#[serde(rename_all = "lowercase")]
pub enum LayoutKind {
    Room,
    Tunnel,
    Outdoor,
}

impl LayoutKind {
    pub const ALL: [LayoutKind; 3] = [LayoutKind::Room, LayoutKind::Tunnel, LayoutKind::Outdoor];

    pub fn name(self) -> &'static str {
        match self {
            LayoutKind::Room => "room",
            LayoutKind::Tunnel => "tunnel",
            LayoutKind::Outdoor => "outdoor",
        }
    }

    /// Parses "room", "tunnel" or "outdoor" (case-insensitive).
    pub fn parse(s: &str) -> Option<LayoutKind> {
        match s.to_ascii_lowercase().as_str() {
            "room" => Some(LayoutKind::Room),
            "tunnel" => Some(LayoutKind::Tunnel),
            "outdoor" => Some(LayoutKind::Outdoor),
            _ => None,
        }
    }

    /// The kind named by a substring of a map's file name, as the reference classifies its maps.
    pub fn from_name(name: &str) -> Option<LayoutKind> {
        let n = name.to_ascii_lowercase();
        LayoutKind::ALL.into_iter().find(|k| n.contains(k.name()))
    }
}

impl std::fmt::Display for LayoutKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// A ground-truth world. `grid` holds only Free and Occupied cells.
#[derive(Debug, Clone)]
pub struct World {
    pub name: String,
    /// Layout family label used in tables ("room", "tunnel", "outdoor", "dungeon", ...).
    pub kind: String,
    pub grid: OccupancyGrid,
    pub start: Pos,
    pub goal: Option<Pos>,
}

impl World {
    /// Number of free cells of the ground truth.
    pub fn free_cells(&self) -> usize {
        self.grid.count(Cell::Free)
    }
}
