//! `imphoton diff A.exr REF.exr`: image error against a reference, and an error image.

use super::CliError;
use crate::accuracy::{Metric, channel_bias, error_concentration, image_error, per_pixel_error};
use crate::film::{ImageMetadata, RgbImage, read_exr_rgb, write_exr};
use clap::Args;
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct DiffArgs {
    /// The image to judge.
    pub image: PathBuf,
    /// The reference.
    pub reference: PathBuf,
    /// Metric of the headline number (all are printed).
    #[arg(long, value_enum, default_value = "relrmse")]
    pub metric: Metric,
    /// Write the per-pixel error of the chosen metric as an EXR (in R, G, B alike).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

pub fn run(args: &DiffArgs) -> Result<(), CliError> {
    let image = read_exr_rgb(&args.image).map_err(CliError::input)?;
    let reference = read_exr_rgb(&args.reference).map_err(CliError::input)?;
    let err = |m| image_error(&image, &reference, m).map_err(CliError::input);
    let bias = channel_bias(&image, &reference).map_err(CliError::input)?;
    say!(
        "{:?} {:.5}  relrmse {:.5}  relrmse-luminance {:.5}  rmse {:.5}  mae {:.5}  bias R {:+.4} G {:+.4} B {:+.4}",
        args.metric,
        err(args.metric)?,
        err(Metric::Relrmse)?,
        err(Metric::RelrmseLuminance)?,
        err(Metric::Rmse)?,
        err(Metric::Mae)?,
        bias[0],
        bias[1],
        bias[2]
    );
    let relative = per_pixel_error(&image, &reference, Metric::Relrmse).map_err(CliError::input)?;
    let shares = error_concentration(&relative, &[0.01, 0.05, 0.25]);
    say!(
        "the worst 1% / 5% / 25% of pixels hold {:.1}% / {:.1}% / {:.1}% of the squared relative error",
        100.0 * shares[0],
        100.0 * shares[1],
        100.0 * shares[2]
    );
    if let Some(out) = &args.out {
        let e = match args.metric {
            Metric::Relrmse => relative,
            other => per_pixel_error(&image, &reference, other).map_err(CliError::input)?,
        };
        let img = RgbImage {
            width: image.width,
            height: image.height,
            pixels: e.iter().map(|&v| [v; 3]).collect(),
        };
        let meta = ImageMetadata::default().with("metric", format!("{:?}", args.metric));
        write_exr(out, &img, None, &meta).map_err(CliError::runtime)?;
    }
    Ok(())
}

#[derive(Args, Debug)]
pub struct CompareArgs {
    /// A checkpoint (`.ckpt`): its film holds the per-pixel sums and squares the test needs.
    pub a: PathBuf,
    pub b: PathBuf,
    /// Call them different beyond this many standard errors.
    #[arg(long, default_value_t = 4.0)]
    pub sigmas: f64,
}

/// `imphoton compare A.ckpt B.ckpt`: do two renders estimate the same image? Exit code 0 if
/// consistent, 3 if not (2 for bad input).
pub fn compare(args: &CompareArgs) -> Result<(), CliError> {
    use crate::coordinator::Checkpoint;
    let a = Checkpoint::read(&args.a).map_err(CliError::input)?;
    let b = Checkpoint::read(&args.b).map_err(CliError::input)?;
    let c = crate::accuracy::compare_films(&a.film, &b.film).map_err(CliError::input)?;
    let consistent = c.consistent(args.sigmas);
    say!(
        "mean z² {:.4} (expected {:.4} ± {:.4}, {:+.2} σ) over {} pixels in {} blocks, {} vs {} phases: {}",
        c.mean_z2,
        c.expected_z2,
        c.standard_error,
        c.sigmas(),
        c.pixels,
        c.blocks,
        a.work.phases,
        b.work.phases,
        if consistent {
            "consistent"
        } else {
            "DIFFERENT"
        }
    );
    if consistent {
        Ok(())
    } else {
        Err(CliError {
            code: 3,
            message: format!(
                "{} and {} differ by more than {} standard errors",
                args.a.display(),
                args.b.display(),
                args.sigmas
            ),
        })
    }
}
