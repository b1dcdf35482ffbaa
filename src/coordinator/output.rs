//! Writing a render's result: the EXR (beauty, luminance, estimated error layer, metadata)
//! and the exposed PNG preview beside it, atomically, with a fallback so a finished render is
//! never lost; and the live preview rewritten while a render runs.

use crate::accuracy::{ErrorMetric, FinalFigures, RareEvents, final_figures};
use crate::film::{
    ChosenExposure, ERROR_CHANNEL, Exposure, FilmData, ImageError, ImageMetadata, write_exr,
    write_png,
};
use std::path::{Path, PathBuf};

/// Where a result was written.
#[derive(Clone, Debug, PartialEq)]
pub struct Written {
    pub exr: PathBuf,
    /// Set when the requested path failed and the fallback was used.
    pub rescued_from: Option<(PathBuf, String)>,
    /// The exposure of the PNG preview, when one was written.
    pub preview: Option<ChosenExposure>,
}

/// The PNG preview that goes with the EXR `out`.
pub fn preview_path(out: &Path) -> PathBuf {
    out.with_extension("png")
}

/// Writes `data`'s mean image to `out` (and, with `preview`, a PNG beside it exposed so). If
/// `out` cannot be written, the EXR goes to the temp directory instead and the result says
/// so; only if that fails too is this an error.
pub fn write_result(
    out: &Path,
    data: &FilmData,
    metadata: &ImageMetadata,
    preview: Option<Exposure>,
) -> Result<Written, ImageError> {
    // What wrote the film is not known here (a salvaged checkpoint or segment): the estimate
    // keeps its safety for rare events.
    write_final_figures(
        out,
        &final_figures(data, RareEvents::Possible, ErrorMetric::Rgb),
        metadata,
        preview,
    )
}

/// [`write_result`] from a render's final figures (the image and its error layer, computed
/// with the image's estimate in one pass: [`crate::accuracy::final_figures`]).
pub fn write_final_figures(
    out: &Path,
    figures: &FinalFigures,
    metadata: &ImageMetadata,
    preview: Option<Exposure>,
) -> Result<Written, ImageError> {
    let image = &figures.image;
    let extra = Some((ERROR_CHANNEL, figures.layer.as_slice()));
    // The preview is encoded beside the EXR on a second thread: at 4K each takes about a
    // second, and a render's end waits for both.
    let (exr, png) = std::thread::scope(|scope| {
        let png = preview.map(|e| scope.spawn(move || write_png(&preview_path(out), image, e)));
        let exr = write_exr(out, image, extra, metadata);
        (exr, png.and_then(|h| h.join().ok()))
    });
    match exr {
        Ok(()) => Ok(Written {
            exr: out.to_path_buf(),
            rescued_from: None,
            // A preview is a convenience: its failure must not fail the render.
            preview: png.and_then(Result::ok),
        }),
        Err(first) => {
            let fallback =
                std::env::temp_dir().join(format!("imphoton-rescued-{}.exr", std::process::id()));
            write_exr(&fallback, image, extra, metadata)?;
            Ok(Written {
                exr: fallback,
                rescued_from: Some((out.to_path_buf(), first.to_string())),
                preview: None,
            })
        }
    }
}

/// Rewrites the PNG preview beside `out` from the merged film (temp file + rename, so a
/// viewer never sees half a picture).
pub fn write_preview(
    out: &Path,
    data: &FilmData,
    exposure: Exposure,
) -> Result<ChosenExposure, ImageError> {
    write_png(&preview_path(out), &data.to_image(), exposure)
}
