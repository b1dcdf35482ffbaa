//! A cheap look through a camera: how much direct light the surfaces it sees carry. Picks the
//! view of an automatically framed scene (a box open to one side shows nothing from the
//! others).

use super::{PathSettings, Transport, trace_radiance};
use crate::camera::Camera;
use crate::spectral::{Wavelengths, XyzWeights, luminance_of_rgb};
use crate::util::{Counters, Rng};
use crate::world::World;

/// Rays per image side of a probe (a regular grid of jittered samples).
pub const PROBE_GRID: u32 = 24;

/// What a probe saw.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct ViewProbe {
    /// Mean luminance over the probe rays (emission seen plus direct light on what they hit).
    pub mean_luminance: f64,
    /// Share of probe rays that saw anything lit.
    pub lit_fraction: f64,
}

/// Traces a `grid` × `grid` set of primary rays through `camera`, each estimating emission and
/// direct light only (delta bounces followed, a few vertices at most). Deterministic.
pub fn probe_view(world: &World, camera: &Camera, grid: u32) -> ViewProbe {
    let settings = PathSettings {
        max_depth: 8,
        rr_depth: 8,
        transport: Transport {
            direct: true,
            indirect_diffuse: false,
            caustics: false,
            camera_specular: true,
            dispersion: false,
        },
        sampler: crate::sampling::SamplerKind::Independent,
        sequence_seed: 0,
    };
    let grid = grid.max(1);
    let mut counters = Counters::default();
    let (mut sum, mut lit) = (0.0f64, 0u32);
    for j in 0..grid {
        for i in 0..grid {
            let mut rng = Rng::keyed(&[0x9e37_79b9, u64::from(i), u64::from(j)]);
            let mut wl = Wavelengths::sample_visible(rng.next_f32());
            let u = rng.next_2d();
            let x = (i as f32 + u[0]) / grid as f32 * camera.width as f32;
            let y = (j as f32 + u[1]) / grid as f32 * camera.height as f32;
            let dir = camera.direction(x, y);
            let l = trace_radiance(
                world,
                camera.position,
                dir,
                &mut wl,
                &mut rng,
                &settings,
                &mut counters,
            );
            if !l.is_finite() {
                continue;
            }
            let y = f64::from(luminance_of_rgb(XyzWeights::new(&wl).rgb(&l)));
            if y > 0.0 {
                sum += y;
                lit += 1;
            }
        }
    }
    let n = f64::from(grid * grid);
    ViewProbe {
        mean_luminance: sum / n,
        lit_fraction: f64::from(lit) / n,
    }
}
