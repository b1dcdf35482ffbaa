//! Low-level helpers every room may use: math re-exports, float error bounds, frames, rng,
//! Morton keys, counters.

mod atomic;
mod cpulist;
mod float;
mod frame;
mod morton;
mod rng;
mod stats;
mod time;

pub use atomic::{AtomicF32, AtomicF64};
pub use cpulist::{CpuListError, format_cpu_list, parse_cpu_list};
pub use float::{gamma, next_float_down, next_float_up, offset_ray_origin};
pub use frame::Frame;
pub use glam::{UVec2, Vec2, Vec3, Vec3A};
pub use morton::morton_cell_key;
pub use rng::{Rng, grid_cell_hash, hash_u64s};
pub use stats::Counters;
pub use time::{DurationParseError, format_duration, parse_duration};
