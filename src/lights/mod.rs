//! Emitters: emissive triangles picked by power (alias table), sampled uniformly by area.
//!
//! Next-event estimation always picks emitters by power. Light paths pick an *emission group*
//! first — the emitters that share a material, one luminaire as far as selection goes — by an
//! [`EmissionSelection`] the renderer may adapt between phases (say, towards the LEDs whose
//! light only merging can carry), then an emitter of the group by power.

use crate::materials::Material;
use crate::sampling::{AliasTable, cosine_hemisphere, uniform_triangle};
use crate::util::{Frame, Vec3, gamma};

/// One emitting triangle.
#[derive(Clone, Debug)]
pub struct Emitter {
    pub v: [Vec3; 3],
    /// Unit geometric normal; the triangle emits to this side only.
    pub n: Vec3,
    pub area: f32,
    pub prim: u32,
    pub material: u32,
}

/// A point sampled on an emitter.
#[derive(Clone, Copy, Debug)]
pub struct LightPoint {
    pub p: Vec3,
    pub p_error: Vec3,
    pub n: Vec3,
    pub prim: u32,
    pub material: u32,
    /// Density of this point per unit area, including the choice of emitter.
    pub pdf_area: f32,
}

/// Every emitter of a scene, with the distribution light sampling and light paths use.
pub struct LightSet {
    emitters: Vec<Emitter>,
    table: AliasTable,
    /// For each triangle of the scene, its emitter index or `u32::MAX`.
    emitter_of_prim: Vec<u32>,
    total_power: f32,
    /// Emission group of each emitter, and per group its emitters by power and its power.
    group_of_emitter: Vec<u32>,
    group_members: Vec<Vec<u32>>,
    group_tables: Vec<AliasTable>,
    /// Probability of each emitter within its group.
    pmf_in_group: Vec<f32>,
    group_power: Vec<f32>,
}

/// How light paths pick an emission group: probabilities per group, summing to one.
#[derive(Clone, Debug, PartialEq)]
pub struct EmissionSelection {
    probability: Vec<f32>,
    cumulative: Vec<f32>,
}

impl EmissionSelection {
    /// Groups picked in proportion to `weights` (non-negative; `None` if none is positive).
    pub fn from_weights(weights: &[f64]) -> Option<Self> {
        let total: f64 = weights.iter().map(|w| w.max(0.0)).sum();
        if !(total > 0.0) || !total.is_finite() {
            return None;
        }
        let probability: Vec<f32> = weights
            .iter()
            .map(|w| (w.max(0.0) / total) as f32)
            .collect();
        let mut running = 0.0f32;
        let cumulative = probability
            .iter()
            .map(|p| {
                running += p;
                running
            })
            .collect();
        Some(Self {
            probability,
            cumulative,
        })
    }

    /// Probability of group `g`.
    #[inline]
    pub fn probability(&self, g: usize) -> f32 {
        self.probability.get(g).copied().unwrap_or(0.0)
    }

    pub fn len(&self) -> usize {
        self.probability.len()
    }

    pub fn is_empty(&self) -> bool {
        self.probability.is_empty()
    }

    /// The group `u` ∈ [0, 1) picks, and `u` rescaled to [0, 1) within it.
    #[inline]
    fn pick(&self, u: f32) -> (usize, f32) {
        let last = self.probability.len().saturating_sub(1);
        let g = self
            .cumulative
            .iter()
            .position(|&c| u < c)
            .unwrap_or(last)
            .min(last);
        // Groups of probability 0 are never picked by a `u` below their end.
        let g = (0..=g)
            .rev()
            .find(|&i| self.probability[i] > 0.0)
            .or_else(|| (g..=last).find(|&i| self.probability[i] > 0.0))
            .unwrap_or(g);
        let start = if g == 0 { 0.0 } else { self.cumulative[g - 1] };
        let p = self.probability[g];
        let v = if p > 0.0 { (u - start) / p } else { 0.0 };
        (g, v.clamp(0.0, 1.0 - f32::EPSILON))
    }
}

impl LightSet {
    /// Collects the emitting triangles. Each is weighted by its power, area·π·(radiance),
    /// where the radiance is mostly its luminance plus a little of its mean, so that an emitter
    /// invisible to the eye but not to the spectrum is still sampled. `None` if nothing emits.
    /// `normals` are the unit geometric normals the world uses (the side each triangle emits to).
    pub fn build(
        triangles: &[[Vec3; 3]],
        normals: &[Vec3],
        tri_material: &[u32],
        materials: &[Material],
    ) -> Option<Self> {
        let mut emitters = Vec::new();
        let mut weights = Vec::new();
        let mut emitter_of_prim = vec![u32::MAX; triangles.len()];
        let material_weight: Vec<f32> = materials
            .iter()
            .map(|m| match &m.emission {
                Some(e) => {
                    let mean = (0..=470).map(|i| e.eval(360.0 + i as f32)).sum::<f32>() / 471.0;
                    0.9 * e.luminance().max(0.0) + 0.1 * mean
                }
                None => 0.0,
            })
            .collect();
        for (prim, (tri, &mat)) in triangles.iter().zip(tri_material).enumerate() {
            let w = material_weight[mat as usize];
            if w <= 0.0 {
                continue;
            }
            let area = 0.5 * (tri[1] - tri[0]).cross(tri[2] - tri[0]).length();
            if !(area > 0.0) {
                continue;
            }
            emitter_of_prim[prim] = emitters.len() as u32;
            emitters.push(Emitter {
                v: *tri,
                n: normals[prim],
                area,
                prim: prim as u32,
                material: mat,
            });
            weights.push(w * area * std::f32::consts::PI);
        }
        let table = AliasTable::new(&weights)?;
        // Emission groups: emitters of one material, in order of first appearance.
        let mut group_of_material: Vec<Option<u32>> = vec![None; materials.len()];
        let mut group_members: Vec<Vec<u32>> = Vec::new();
        let mut group_of_emitter = Vec::with_capacity(emitters.len());
        for (i, e) in emitters.iter().enumerate() {
            let g = *group_of_material[e.material as usize].get_or_insert_with(|| {
                group_members.push(Vec::new());
                (group_members.len() - 1) as u32
            });
            group_members[g as usize].push(i as u32);
            group_of_emitter.push(g);
        }
        let mut pmf_in_group = vec![0.0f32; emitters.len()];
        let mut group_tables = Vec::with_capacity(group_members.len());
        let mut group_power = Vec::with_capacity(group_members.len());
        for members in &group_members {
            let w: Vec<f32> = members.iter().map(|&i| weights[i as usize]).collect();
            let t = AliasTable::new(&w)?;
            for (k, &i) in members.iter().enumerate() {
                pmf_in_group[i as usize] = t.pmf(k);
            }
            group_power.push(w.iter().sum());
            group_tables.push(t);
        }
        Some(Self {
            emitters,
            table,
            emitter_of_prim,
            total_power: weights.iter().sum(),
            group_of_emitter,
            group_members,
            group_tables,
            pmf_in_group,
            group_power,
        })
    }

    /// Emission groups (emitters sharing a material).
    pub fn group_count(&self) -> usize {
        self.group_members.len()
    }

    /// Each group's share of the total power: the selection light paths start with.
    pub fn power_shares(&self) -> Vec<f64> {
        let total: f64 = self.group_power.iter().map(|&p| p as f64).sum();
        self.group_power.iter().map(|&p| p as f64 / total).collect()
    }

    /// Light paths picking groups by power: the same distribution as next-event estimation.
    pub fn selection_by_power(&self) -> EmissionSelection {
        EmissionSelection::from_weights(&self.power_shares())
            .unwrap_or_else(|| EmissionSelection::from_weights(&[1.0]).expect("one group"))
    }

    /// The emission group of triangle `prim`, if it emits.
    #[inline]
    pub fn group_of_prim(&self, prim: u32) -> Option<u32> {
        match self.emitter_of_prim.get(prim as usize) {
            Some(&i) if i != u32::MAX => Some(self.group_of_emitter[i as usize]),
            _ => None,
        }
    }

    /// Area density with which a light path under `selection` starts on triangle `prim`.
    #[inline]
    pub fn pdf_emission_area(&self, selection: &EmissionSelection, prim: u32) -> f32 {
        match self.emitter_of_prim.get(prim as usize) {
            Some(&i) if i != u32::MAX => {
                let i = i as usize;
                selection.probability(self.group_of_emitter[i] as usize) * self.pmf_in_group[i]
                    / self.emitters[i].area
            }
            _ => 0.0,
        }
    }

    pub fn len(&self) -> usize {
        self.emitters.len()
    }

    pub fn is_empty(&self) -> bool {
        self.emitters.is_empty()
    }

    pub fn emitters(&self) -> &[Emitter] {
        &self.emitters
    }

    /// Sum of the sampling weights (a power proxy, in the scene's units).
    pub fn total_power(&self) -> f32 {
        self.total_power
    }

    /// Picks an emitter by power and a uniform point on it.
    #[inline]
    pub fn sample_point(&self, u_pick: f32, u: [f32; 2]) -> LightPoint {
        let (i, pmf) = self.table.sample(u_pick);
        let e = &self.emitters[i];
        let b = uniform_triangle(u);
        let terms = [e.v[0] * b[0], e.v[1] * b[1], e.v[2] * b[2]];
        let p = terms[0] + terms[1] + terms[2];
        let p_error = (terms[0].abs() + terms[1].abs() + terms[2].abs()) * gamma(6);
        LightPoint {
            p,
            p_error,
            n: e.n,
            prim: e.prim,
            material: e.material,
            pdf_area: pmf / e.area,
        }
    }

    /// Area density with which [`LightSet::sample_point`] picks a point on triangle `prim`.
    #[inline]
    pub fn pdf_area(&self, prim: u32) -> f32 {
        match self.emitter_of_prim.get(prim as usize) {
            Some(&i) if i != u32::MAX => {
                self.table.pmf(i as usize) / self.emitters[i as usize].area
            }
            _ => 0.0,
        }
    }

    /// Starts a light path: an emission group by `selection`, an emitter of it by power, a
    /// uniform point on it and a cosine-weighted direction on the emitting side. Returns the
    /// point (its `pdf_area` the emission density), the direction, the direction's solid-angle
    /// density and the group.
    #[inline]
    pub fn sample_emission(
        &self,
        selection: &EmissionSelection,
        u_pick: f32,
        u_pos: [f32; 2],
        u_dir: [f32; 2],
    ) -> (LightPoint, Vec3, f32, u32) {
        let (g, u) = selection.pick(u_pick);
        let g = g.min(self.group_tables.len() - 1);
        let (k, pmf) = self.group_tables[g].sample(u);
        let i = self.group_members[g][k] as usize;
        let e = &self.emitters[i];
        let b = uniform_triangle(u_pos);
        let terms = [e.v[0] * b[0], e.v[1] * b[1], e.v[2] * b[2]];
        let p = terms[0] + terms[1] + terms[2];
        let point = LightPoint {
            p,
            p_error: (terms[0].abs() + terms[1].abs() + terms[2].abs()) * gamma(6),
            n: e.n,
            prim: e.prim,
            material: e.material,
            pdf_area: selection.probability(g) * pmf / e.area,
        };
        let local = cosine_hemisphere(u_dir);
        let dir = Frame::from_normal(point.n).to_world(local);
        (point, dir, local.z * std::f32::consts::FRAC_1_PI, g as u32)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::{MaterialDesc, SurfaceDesc};
    use crate::spectral::Spectrum;
    use crate::util::Rng;

    fn emitting(scale: f32) -> Material {
        Material::from_desc(
            &MaterialDesc {
                name: "e".into(),
                surface: SurfaceDesc::Black,
                emission: Some(Spectrum::Constant(scale)),
                reflectance_texture: None,
            },
            1.0,
        )
    }

    #[test]
    fn light_points_are_picked_by_power_with_matching_area_pdfs() {
        // Two emitters: area 2 at radiance 1, area 0.5 at radiance 4 — equal power.
        let tris = vec![
            [
                Vec3::ZERO,
                Vec3::new(2.0, 0.0, 0.0),
                Vec3::new(0.0, 2.0, 0.0),
            ],
            [
                Vec3::new(5.0, 0.0, 0.0),
                Vec3::new(6.0, 0.0, 0.0),
                Vec3::new(5.0, 1.0, 0.0),
            ],
            [
                Vec3::new(9.0, 0.0, 0.0),
                Vec3::new(10.0, 0.0, 0.0),
                Vec3::new(9.0, 1.0, 0.0),
            ],
        ];
        let materials = vec![
            emitting(1.0),
            emitting(4.0),
            Material::from_desc(
                &MaterialDesc {
                    name: "d".into(),
                    surface: SurfaceDesc::Black,
                    emission: None,
                    reflectance_texture: None,
                },
                1.0,
            ),
        ];
        let lights = LightSet::build(&tris, &[Vec3::Z; 3], &[0, 1, 2], &materials).unwrap();
        assert_eq!(lights.len(), 2);
        assert_eq!(lights.pdf_area(2), 0.0);
        let mut rng = Rng::new(3, 3);
        let n = 100_000;
        let mut first = 0;
        let mut inv_pdf_sum = 0.0f64;
        for _ in 0..n {
            let lp = lights.sample_point(rng.next_f32(), rng.next_2d());
            assert!((lp.pdf_area - lights.pdf_area(lp.prim)).abs() < 1e-6);
            if lp.prim == 0 {
                first += 1;
            }
            inv_pdf_sum += 1.0 / lp.pdf_area as f64;
        }
        // E[1/pdf] = total emitting area = 2.5.
        assert!(
            (inv_pdf_sum / n as f64 - 2.5).abs() < 0.02,
            "{}",
            inv_pdf_sum / n as f64
        );
        let sd = (n as f64 * 0.25).sqrt();
        assert!((first as f64 - n as f64 * 0.5).abs() < 5.0 * sd);
    }

    #[test]
    fn a_scene_without_emission_has_no_light_set() {
        let tris = vec![[Vec3::ZERO, Vec3::X, Vec3::Y]];
        let m = Material::from_desc(
            &MaterialDesc {
                name: "d".into(),
                surface: SurfaceDesc::Black,
                emission: None,
                reflectance_texture: None,
            },
            1.0,
        );
        assert!(LightSet::build(&tris, &[Vec3::Z], &[0], &[m]).is_none());
    }

    #[test]
    fn emission_groups_follow_their_selection_and_densities_match() {
        // Material 0: two triangles (areas 2 and 0.5), material 1: one (area 0.5).
        let tris = vec![
            [
                Vec3::ZERO,
                Vec3::new(2.0, 0.0, 0.0),
                Vec3::new(0.0, 2.0, 0.0),
            ],
            [
                Vec3::new(5.0, 0.0, 0.0),
                Vec3::new(6.0, 0.0, 0.0),
                Vec3::new(5.0, 1.0, 0.0),
            ],
            [
                Vec3::new(9.0, 0.0, 0.0),
                Vec3::new(10.0, 0.0, 0.0),
                Vec3::new(9.0, 1.0, 0.0),
            ],
        ];
        let materials = vec![emitting(1.0), emitting(4.0)];
        let lights = LightSet::build(&tris, &[Vec3::Z; 3], &[0, 0, 1], &materials).unwrap();
        assert_eq!(lights.group_count(), 2);
        let shares = lights.power_shares();
        assert!((shares[0] - 2.5 / 4.5).abs() < 1e-5, "{shares:?}");
        let selection = EmissionSelection::from_weights(&[0.2, 0.8]).unwrap();
        let mut rng = Rng::new(5, 5);
        let n = 100_000;
        let mut in_second = 0;
        let mut inv_pdf_sum = 0.0f64;
        for _ in 0..n {
            let (lp, _, _, g) =
                lights.sample_emission(&selection, rng.next_f32(), rng.next_2d(), rng.next_2d());
            assert_eq!(Some(g), lights.group_of_prim(lp.prim));
            let pdf = lights.pdf_emission_area(&selection, lp.prim);
            assert!(
                (lp.pdf_area - pdf).abs() < 1e-5 * pdf,
                "{} vs {pdf}",
                lp.pdf_area
            );
            in_second += usize::from(g == 1);
            inv_pdf_sum += 1.0 / lp.pdf_area as f64;
        }
        let sd = (n as f64 * 0.16).sqrt();
        assert!((in_second as f64 - 0.8 * n as f64).abs() < 5.0 * sd);
        // E[1/pdf] = total emitting area, whatever the selection.
        assert!(
            (inv_pdf_sum / n as f64 - 3.0).abs() < 0.03,
            "{}",
            inv_pdf_sum / n as f64
        );
        // A group of probability zero is never started from.
        let only_first = EmissionSelection::from_weights(&[1.0, 0.0]).unwrap();
        for k in 0..1000 {
            let (_, _, _, g) =
                lights.sample_emission(&only_first, k as f32 / 1000.0, [0.3, 0.3], [0.5, 0.5]);
            assert_eq!(g, 0);
        }
    }
}
