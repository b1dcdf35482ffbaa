//! Sampling routines: warps from the unit square with their densities, alias tables, and the
//! samplers paths draw their random numbers from (Owen-scrambled Sobol or independent).

mod alias;
mod sampler;
mod sobol;
mod warps;

pub use alias::AliasTable;
pub use sampler::{
    Draw, PathSampler, RecordingSampler, Role, SOBOL_VERTICES, Sampler, SamplerKind, dimension_slot,
};
pub use sobol::{
    fraction_to_f32, owen_scramble, scrambled_sobol_1d_bits, scrambled_sobol_2d_bits,
    sobol_pair_bits,
};
pub use warps::{
    concentric_disk, cosine_hemisphere, cosine_hemisphere_pdf, power_heuristic, uniform_sphere,
    uniform_sphere_pdf, uniform_triangle,
};
