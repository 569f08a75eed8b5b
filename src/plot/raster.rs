//! PNG copies of the SVG figures, rendered by resvg (cargo feature `png`), with text in
//! the system's fonts (DejaVu Sans where installed). Without the feature, [`ENABLED`] is
//! false and [`write_png`] says how to turn it on.

use std::path::Path;

/// Whether this build writes PNG files.
pub const ENABLED: bool = cfg!(feature = "png");

/// Pixels per SVG unit: figures are rendered at twice their size, for print.
pub const SCALE: f32 = 2.0;

/// Why a PNG copy was not written.
#[derive(Debug, thiserror::Error)]
pub enum PngError {
    /// The SVG did not parse (a defect of ours).
    #[error("not a valid SVG: {0}")]
    Svg(String),
    /// The canvas is too large to allocate.
    #[error("cannot render {0}x{1} pixels")]
    Size(u32, u32),
    /// The file could not be written.
    #[error("{path}: {reason}")]
    Write {
        /// The file.
        path: String,
        /// Why.
        reason: String,
    },
    /// This build has no PNG output.
    #[error("{0}: this doie was built without PNG output; build with `--features png`")]
    Disabled(String),
}

/// Renders `svg` to a PNG file at `path`.
#[cfg(feature = "png")]
pub fn write_png(svg: &str, path: &Path) -> Result<(), PngError> {
    use resvg::{tiny_skia, usvg};
    let mut opt = usvg::Options::default();
    let db = opt.fontdb_mut();
    db.load_system_fonts();
    if db
        .faces()
        .any(|f| f.families.iter().any(|(name, _)| name == "DejaVu Sans"))
    {
        db.set_sans_serif_family("DejaVu Sans");
    }
    let tree = usvg::Tree::from_str(svg, &opt).map_err(|e| PngError::Svg(e.to_string()))?;
    let size = tree.size().to_int_size();
    let (w, h) = (
        (size.width() as f32 * SCALE).ceil() as u32,
        (size.height() as f32 * SCALE).ceil() as u32,
    );
    let mut pixmap = tiny_skia::Pixmap::new(w, h).ok_or(PngError::Size(w, h))?;
    resvg::render(
        &tree,
        tiny_skia::Transform::from_scale(SCALE, SCALE),
        &mut pixmap.as_mut(),
    );
    pixmap.save_png(path).map_err(|e| PngError::Write {
        path: path.display().to_string(),
        reason: e.to_string(),
    })
}

/// Without the `png` feature: an error naming the feature.
#[cfg(not(feature = "png"))]
pub fn write_png(_svg: &str, path: &Path) -> Result<(), PngError> {
    Err(PngError::Disabled(path.display().to_string()))
}

/// Whether the system has a font for the figures' text (PNG output only).
#[cfg(feature = "png")]
pub fn has_fonts() -> bool {
    let mut db = resvg::usvg::fontdb::Database::new();
    db.load_system_fonts();
    !db.is_empty()
}
