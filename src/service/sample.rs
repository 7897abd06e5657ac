//! Sample requests for load tests, examples and integration tests: the belief of a simulated
//! exploration after a few nearest-frontier steps, as a client would send it, and small
//! hand-made beliefs.

use super::api;
use crate::map::ros::to_ros_int8;
use crate::map::{Cell, OccupancyGrid, Pos};
use crate::plan::{Task, make_planner};
use crate::sim::load::{LoadOptions, load_world};
use crate::sim::{Episode, EpisodeConfig};

/// The belief and pose after `steps` nearest-frontier steps on `map` (a file or
/// `generated:KIND:SEED`), as a [`api::PlanRequest`] for `planner` with ROS int8 cells.
pub fn exploration_request(
    map: &str,
    steps: usize,
    planner: &str,
) -> Result<api::PlanRequest, String> {
    let world = load_world(map, &LoadOptions::default()).map_err(|e| e.to_string())?;
    let mut ep =
        Episode::new(world, EpisodeConfig::new(Task::Explore)).map_err(|e| e.to_string())?;
    let mut p = make_planner("nearest", Task::Explore).map_err(|e| e.to_string())?;
    for _ in 0..steps {
        if ep.is_done() {
            break;
        }
        let d = p.plan(&ep.context()).map_err(|e| e.to_string())?;
        ep.apply(&d).map_err(|e| e.to_string())?;
    }
    Ok(episode_request(&ep, planner))
}

/// An episode's belief, robot pose and (in navigation) goal as a [`api::PlanRequest`] for
/// `planner`, with ROS int8 cells: what a robot in that episode would send.
pub fn episode_request(ep: &Episode, planner: &str) -> api::PlanRequest {
    grid_request(ep.belief(), ep.robot(), ep.task(), ep.goal(), planner)
}

/// A grid, the robot's cell and (in navigation) the goal's cell as a [`api::PlanRequest`] for
/// `planner`, with ROS int8 cells and the poses at cell centres.
pub fn grid_request(
    b: &OccupancyGrid,
    robot: Pos,
    task: Task,
    goal: Option<Pos>,
    planner: &str,
) -> api::PlanRequest {
    let at = |p| {
        let w = b.cell_to_world(p);
        api::Point { x: w[0], y: w[1] }
    };
    let robot = at(robot);
    api::PlanRequest {
        grid: api::GridIn {
            width: b.width() as u32,
            height: b.height() as u32,
            resolution: b.resolution(),
            origin: api::Point {
                x: b.origin()[0],
                y: b.origin()[1],
            },
            data: Some(to_ros_int8(b).into_iter().map(i64::from).collect()),
            png_base64: None,
            occupied_threshold: None,
            free_threshold: None,
            cells: None,
        },
        pose: api::Pose {
            x: robot.x,
            y: robot.y,
            yaw: 0.0,
        },
        task: match task {
            Task::Explore => api::TaskName::Explore,
            Task::Navigate => api::TaskName::Navigate,
        },
        goal: goal.map(at),
        planner: planner.to_string(),
        n_predictions: 0,
        extras: api::Extras::default(),
        deadline_ms: 0,
        goal_tolerance: 0.0,
        robot_radius: 0.0,
    }
}

/// Two rooms 40x21 at 0.4 m joined by a three-cell door (y = 9..=11) in the wall at x = 19, open
/// or shut; the far end of the second room (x > 30) unknown.
pub fn two_rooms(door_open: bool) -> OccupancyGrid {
    let (w, h) = (40, 21);
    OccupancyGrid::from_fn(w, h, 0.4, [0.0, 0.0], |x, y| {
        if x == 0 || y == 0 || x == w - 1 || y == h - 1 {
            Cell::Occupied
        } else if x == 19 {
            if door_open && (9..=11).contains(&y) {
                Cell::Free
            } else {
                Cell::Occupied
            }
        } else if x > 30 {
            Cell::Unknown
        } else {
            Cell::Free
        }
    })
    .expect("a 40x21 grid is valid")
}

/// The protobuf form of a request built by [`exploration_request`] (or any request with `data`).
pub fn to_proto(r: &api::PlanRequest) -> super::proto::PlanRequest {
    use super::proto as pb;
    let g = &r.grid;
    pb::PlanRequest {
        grid: Some(pb::Grid {
            width: g.width,
            height: g.height,
            resolution: g.resolution,
            origin: Some(pb::Point {
                x: g.origin.x,
                y: g.origin.y,
            }),
            data: g.data.iter().flatten().map(|&v| v as i8 as u8).collect(),
            occupied_threshold: g.occupied_threshold.unwrap_or(0),
            free_threshold: g.free_threshold.unwrap_or(0),
            png: Vec::new(),
        }),
        pose: Some(pb::Pose {
            x: r.pose.x,
            y: r.pose.y,
            yaw: r.pose.yaw,
        }),
        task: match r.task {
            api::TaskName::Explore => pb::Task::Explore as i32,
            api::TaskName::Navigate => pb::Task::Navigate as i32,
        },
        goal: r.goal.map(|p| pb::Point { x: p.x, y: p.y }),
        planner: r.planner.clone(),
        n_predictions: r.n_predictions,
        extras: Some(pb::Extras {
            predictions: r.extras.predictions,
            probability: r.extras.probability,
            graph: r.extras.graph,
            png: r.extras.png,
        }),
        deadline_ms: r.deadline_ms,
        goal_tolerance: r.goal_tolerance,
        robot_radius: r.robot_radius,
    }
}
