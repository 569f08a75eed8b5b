//! Figures drawn from run folders ([`figures`]) with our own SVG writer ([`svg`]):
//! learning, success, coverage and exploration curves with a band of one standard
//! deviation over seeds or every seed's curve, cumulative success, state-visitation
//! maps (paper figure 4) and knownness maps.

pub mod figures;
pub mod paper;
pub mod raster;
pub mod svg;

pub use figures::{draw_all, draw_folder, CurveStyle, PlotOptions};
pub use svg::PALETTE;
pub use svg::{
    colour, grid, method_colour, text_width, ticks, Heatmap, LineChart, Scatter, SeedCurve,
    Segment, Series,
};
