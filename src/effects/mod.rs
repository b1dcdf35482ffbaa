//! Simulate only the effects a scene calls for: analyses the frozen world and decides, with a
//! reason for each, which transport the renderer must simulate (direct light, indirect
//! diffuse light, caustics, camera specular chains, dispersion), whether light paths and
//! imphoton maps are needed at all, and how deep camera chains go.
//!
//! An effect is switched off only when the scene makes it impossible, so that `auto` never
//! changes the converged image:
//! - direct light needs a non-delta (diffuse or glossy) surface with non-zero reflectance;
//! - caustics need mirrors or glass (delta lobes) and a reflecting non-delta surface;
//! - indirect light needs a reflecting non-delta surface that can light another one:
//!   impossible when there is none, or when nothing redirects light (no mirrors, glass,
//!   narrow glossy lobes or rough transmission) and every reflecting triangle lies in one
//!   plane facing one way (a plane cannot light itself). Glossy transport is counted with
//!   diffuse: a path's class is its number of non-delta vertices;
//! - camera specular chains need a mirror or glass triangle inside the view frustum;
//! - dispersion needs a wavelength-dependent index.
//!
//! Probe paths (camera rays through a grid of pixels, light paths from the emitters, traced
//! with the renderer's own sampling) only report how common an effect is; they never switch
//! one off, since a rare effect a probe misses would still change the converged image.

use crate::integrator::Transport;
use crate::materials::{LobeFlags, Material, TransportMode};
use crate::util::{Rng, Vec3, offset_ray_origin};
use crate::world::World;
use std::fmt;

/// Light paths traced by the analysis.
pub const LIGHT_PROBES: usize = 1 << 16;
/// Camera rays traced by the analysis (a 64×64 grid).
pub const CAMERA_PROBES: usize = 64 * 64;
const MAX_CHAIN: u32 = 256;

/// One decision and why.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Finding {
    pub effect: &'static str,
    pub needed: bool,
    pub reason: String,
}

/// The analysis of one scene.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct EffectPlan {
    pub findings: Vec<Finding>,
    /// What the analysis says the scene needs.
    pub transport: Transport,
    /// Longest chain of mirror/glass bounces a camera probe followed.
    pub camera_chain: u32,
}

/// What the user asked for.
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum EffectsChoice {
    /// Simulate everything the renderer can.
    All,
    /// What the analysis finds necessary.
    Auto,
    /// Exactly these (an effect left out is not simulated even if the scene has it).
    Only(Transport),
}

#[derive(Debug, Clone, PartialEq)]
pub struct EffectsParseError(pub String);

impl fmt::Display for EffectsParseError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "--effects {:?}: expected all, auto, or a comma list of direct, indirect, caustics, camera-specular, dispersion",
            self.0
        )
    }
}

impl std::error::Error for EffectsParseError {}

impl EffectsChoice {
    pub fn parse(text: &str) -> Result<Self, EffectsParseError> {
        match text.trim() {
            "all" => return Ok(Self::All),
            "auto" => return Ok(Self::Auto),
            _ => {}
        }
        let mut t = Transport {
            direct: false,
            indirect_diffuse: false,
            caustics: false,
            camera_specular: false,
            dispersion: false,
        };
        for name in text.split(',').map(str::trim).filter(|s| !s.is_empty()) {
            match name {
                "direct" => t.direct = true,
                "indirect" | "indirect-diffuse" => t.indirect_diffuse = true,
                "caustics" => t.caustics = true,
                "camera-specular" | "specular" => t.camera_specular = true,
                "dispersion" => t.dispersion = true,
                _ => return Err(EffectsParseError(text.to_string())),
            }
        }
        Ok(Self::Only(t))
    }

    /// The transport to simulate given the scene's plan.
    pub fn resolve(&self, plan: &EffectPlan) -> Transport {
        match self {
            Self::All => Transport::ALL,
            Self::Auto => plan.transport,
            Self::Only(t) => *t,
        }
    }
}

/// A non-delta (diffuse or glossy) surface that scatters some light: where next-event
/// estimation lights a path, and where light bounces on as indirect light.
fn reflects(m: &Material) -> bool {
    m.is_non_delta() && m.max_albedo() > 0.0
}

/// A material that sends light on without gathering it (delta lobes, glossy lobes too narrow
/// to gather, rough transmission): light can come back to the plane it left through it.
fn redirects(m: &Material) -> bool {
    m.is_delta()
        || (m.is_non_delta() && !m.gathers())
        || m.flags().contains(LobeFlags::TRANSMISSION)
}

/// Follows a mirror/glass chain from a hit by sampling the BSDF; returns the first non-delta
/// hit, the chain length and whether a dispersive interface was crossed.
fn follow_chain(
    world: &World,
    mut hit: crate::world::SurfaceHit,
    mut d: Vec3,
    rng: &mut Rng,
    mode: TransportMode,
) -> (Option<crate::world::SurfaceHit>, u32, bool) {
    let mut chain = 0;
    let mut dispersive = false;
    loop {
        let mat = world.material(hit.material);
        if !mat.is_delta() {
            return (Some(hit), chain, dispersive);
        }
        if chain >= MAX_CHAIN {
            return (None, chain, dispersive);
        }
        dispersive |= mat.is_dispersive();
        let mut wl = crate::spectral::Wavelengths::fixed([550.0; 4]);
        let Some(s) = mat.sample(-d, &hit.geo, &mut wl, rng.next_f32(), rng.next_2d(), mode) else {
            return (None, chain, dispersive);
        };
        chain += 1;
        d = s.wi;
        match world.trace_from(&hit, d) {
            Some(h) => hit = h,
            None => return (None, chain, dispersive),
        }
    }
}

/// True if every triangle with a reflecting diffuse material lies in one plane with the same
/// facing (then, without mirrors or glass, no diffuse surface can light another).
fn diffuse_in_one_plane(world: &World) -> bool {
    let tolerance = 1e-5 * world.radius().max(1.0);
    let mut plane: Option<(Vec3, f32)> = None;
    for t in 0..world.triangle_count() as u32 {
        if !reflects(world.material(world.triangle_material(t))) {
            continue;
        }
        let n = world.triangle_normal(t);
        let v = world.triangle(t);
        match plane {
            None => plane = Some((n, n.dot(v[0]))),
            Some((n0, d0)) => {
                if n.dot(n0) < 1.0 - 1e-5 || v.iter().any(|p| (n0.dot(*p) - d0).abs() > tolerance) {
                    return false;
                }
            }
        }
    }
    true
}

fn percent(count: usize, of: usize) -> String {
    let p = 100.0 * count as f64 / of.max(1) as f64;
    if p >= 1.0 {
        format!("{p:.0}%")
    } else {
        format!("{p:.2}%")
    }
}

/// Analyses `world`.
pub fn analyse(world: &World) -> EffectPlan {
    let materials = &world.materials;
    let diffuse: Vec<&Material> = materials.iter().filter(|m| reflects(m)).collect();
    let delta = materials.iter().filter(|m| m.is_delta()).count();
    let dispersive: Vec<&str> = materials
        .iter()
        .filter(|m| m.is_dispersive())
        .map(|m| m.name.as_str())
        .collect();
    let redirecting = materials.iter().filter(|m| redirects(m)).count();
    let mut rng = Rng::new(0x5eed_effe, 7);

    // Camera probes.
    let cam = &world.camera;
    let (mut meets_delta, mut reaches_diffuse, mut camera_chain, mut camera_dispersive) =
        (0, 0, 0u32, false);
    for j in 0..64 {
        for i in 0..64 {
            let px = ((i as f32 + rng.next_f32()) / 64.0 * cam.width as f32) as u32;
            let py = ((j as f32 + rng.next_f32()) / 64.0 * cam.height as f32) as u32;
            let (o, d) =
                cam.generate_ray(px.min(cam.width - 1), py.min(cam.height - 1), rng.next_2d());
            let Some(hit) = world.intersect(o, d, f32::INFINITY) else {
                continue;
            };
            let (end, chain, disp) = follow_chain(world, hit, d, &mut rng, TransportMode::Radiance);
            if chain > 0 {
                meets_delta += 1;
            }
            camera_chain = camera_chain.max(chain);
            camera_dispersive |= disp;
            if end.is_some_and(|h| reflects(world.material(h.material))) {
                reaches_diffuse += 1;
            }
        }
    }

    // Light probes.
    let (mut first_diffuse, mut caustic, mut indirect, mut light_dispersive) = (0, 0, 0, false);
    let by_power = world.lights.selection_by_power();
    for _ in 0..LIGHT_PROBES {
        let (lp, dir, _, _) =
            world
                .lights
                .sample_emission(&by_power, rng.next_f32(), rng.next_2d(), rng.next_2d());
        let o = offset_ray_origin(lp.p, lp.p_error, lp.n, dir);
        let Some(hit) = world.intersect(o, dir, f32::INFINITY) else {
            continue;
        };
        let (end, chain, disp) = follow_chain(world, hit, dir, &mut rng, TransportMode::Importance);
        light_dispersive |= disp;
        let Some(end) = end.filter(|h| reflects(world.material(h.material))) else {
            continue;
        };
        if chain > 0 {
            caustic += 1;
        } else {
            first_diffuse += 1;
        }
        // One diffuse bounce on: does it reach a reflecting surface (through glass or not)?
        let n = if dir.dot(end.geo.ng) < 0.0 {
            end.geo.ng
        } else {
            -end.geo.ng
        };
        let local = crate::sampling::cosine_hemisphere(rng.next_2d());
        let wi = crate::util::Frame::from_normal(n).to_world(local);
        if let Some(next) = world.trace_from(&end, wi) {
            let (end2, _, disp2) =
                follow_chain(world, next, wi, &mut rng, TransportMode::Importance);
            light_dispersive |= disp2;
            if end2.is_some_and(|h| reflects(world.material(h.material))) {
                indirect += 1;
            }
        }
    }

    // Certain impossibilities (see the module notes).
    let delta_visible = (0..world.triangle_count() as u32).any(|t| {
        world.material(world.triangle_material(t)).is_delta() && cam.might_see(&world.triangle(t))
    });
    let one_plane = redirecting == 0 && diffuse_in_one_plane(world);

    let mut findings = Vec::new();
    let direct = !diffuse.is_empty();
    findings.push(Finding {
        effect: "direct light",
        needed: direct,
        reason: if direct {
            format!(
                "{} emitting triangle(s) light {} diffuse material(s)",
                world.lights.len(),
                diffuse.len()
            )
        } else {
            "no diffuse surface reflects light".into()
        },
    });
    let indirect_needed = !diffuse.is_empty() && !one_plane;
    findings.push(Finding {
        effect: "indirect diffuse",
        needed: indirect_needed,
        reason: if diffuse.is_empty() {
            "no diffuse surface reflects light".into()
        } else if one_plane {
            "every reflecting diffuse triangle lies in one plane and no mirror or glass returns light: a plane cannot light itself".into()
        } else if indirect == 0 {
            format!("diffuse surfaces in more than one plane can light each other (no probe light path of {LIGHT_PROBES} did, so it is rare, but it cannot be ruled out)")
        } else {
            format!("{} of {LIGHT_PROBES} probe light paths reach a second reflecting surface after a diffuse bounce", percent(indirect, LIGHT_PROBES))
        },
    });
    let caustics_needed = delta > 0 && !diffuse.is_empty();
    findings.push(Finding {
        effect: "caustics",
        needed: caustics_needed,
        reason: if delta == 0 {
            "no mirror or glass in the scene".into()
        } else if diffuse.is_empty() {
            "no diffuse surface for mirrors or glass to focus light on".into()
        } else {
            format!(
                "{} of probe light paths reach a diffuse surface through mirrors or glass",
                percent(caustic, LIGHT_PROBES)
            )
        },
    });
    let specular_needed = delta_visible;
    findings.push(Finding {
        effect: "camera specular chains",
        needed: specular_needed,
        reason: if delta == 0 {
            "no mirror or glass in the scene".into()
        } else if !delta_visible {
            "no mirror or glass triangle lies in the view".into()
        } else {
            format!(
                "{} of camera rays meet mirrors or glass, chains up to {camera_chain} bounce(s)",
                percent(meets_delta, CAMERA_PROBES)
            )
        },
    });
    let dispersion_needed = !dispersive.is_empty();
    findings.push(Finding {
        effect: "dispersion",
        needed: dispersion_needed,
        reason: if dispersion_needed {
            let reached = if camera_dispersive || light_dispersive { "probe paths cross it" } else { "no probe path crossed it yet" };
            format!("{} has a wavelength-dependent index ({reached}): wavelengths split there, secondaries are dropped", dispersive.join(", "))
        } else {
            "no dispersive material: the four wavelengths of a path always travel together".into()
        },
    });
    let transport = Transport {
        direct,
        indirect_diffuse: indirect_needed,
        caustics: caustics_needed,
        camera_specular: specular_needed,
        dispersion: dispersion_needed,
    };
    let forward = transport.needs_light_paths();
    findings.push(Finding {
        effect: "forward pass",
        needed: forward,
        reason: if forward {
            let depth = if transport.indirect_diffuse {
                "until Russian roulette"
            } else {
                "ending at their first diffuse vertex"
            };
            format!(
                "light paths carry {} ({depth})",
                [
                    ("indirect light", transport.indirect_diffuse),
                    ("caustics", transport.caustics)
                ]
                .iter()
                .filter(|x| x.1)
                .map(|x| x.0)
                .collect::<Vec<_>>()
                .join(" and ")
            )
        } else {
            "nothing reaches the camera through light paths: direct light and emission suffice"
                .into()
        },
    });
    findings.push(Finding {
        effect: "imphoton map",
        needed: forward,
        reason: if forward {
            format!(
                "{} of camera rays end on diffuse surfaces, where light paths gather",
                percent(reaches_diffuse, CAMERA_PROBES)
            )
        } else {
            "no forward pass".into()
        },
    });
    let _ = first_diffuse;
    EffectPlan {
        findings,
        transport,
        camera_chain,
    }
}

impl EffectPlan {
    /// Whether camera paths need imphoton maps (and so the forward pass runs).
    pub fn needs_map(&self) -> bool {
        self.findings
            .iter()
            .any(|f| f.effect == "imphoton map" && f.needed)
    }

    /// A table of the decisions and their reasons.
    pub fn describe(&self) -> String {
        let mut out = String::new();
        for f in &self.findings {
            out += &format!(
                "  {:<24} {:<4} {}\n",
                f.effect,
                if f.needed { "on" } else { "off" },
                f.reason
            );
        }
        out
    }

    /// The decisions as JSON.
    pub fn to_json(&self) -> String {
        let items: Vec<String> = self
            .findings
            .iter()
            .map(|f| {
                format!(
                    "{{\"effect\":{:?},\"needed\":{},\"reason\":{:?}}}",
                    f.effect, f.needed, f.reason
                )
            })
            .collect();
        format!(
            "{{\"effects\":[{}],\"camera_chain\":{}}}",
            items.join(","),
            self.camera_chain
        )
    }
}
