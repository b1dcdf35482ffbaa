//! Accuracy: image error metrics against references, and (from the film's moments) the
//! estimated error of a render in progress.

mod compare;
mod estimate;
mod halting;
mod metrics;

pub use compare::{CompareError, FilmComparison, compare_films};
pub use estimate::{
    ErrorEstimate, ErrorMetric, FinalFigures, RareEvents, estimate_error, estimate_error_sampled,
    estimate_error_with, final_figures, per_pixel_estimated_error, pixel_squared_error,
};
pub use halting::{ConvergenceFit, error_bound, normal_quantile};
pub use metrics::{
    ImageError as MetricInputError, Metric, channel_bias, error_concentration, image_error,
    per_pixel_error,
};
