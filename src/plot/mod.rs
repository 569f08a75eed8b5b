//! Figures drawn from run folders ([`figures`]) with our own SVG writer ([`svg`]):
//! learning, success, coverage and exploration curves with a band of one standard
//! deviation over seeds, state-visitation maps (paper figure 4) and knownness maps.

pub mod figures;
pub mod paper;
pub mod raster;
pub mod svg;

pub use figures::{draw_all, draw_folder, PlotOptions};
pub use svg::PALETTE;
pub use svg::{colour, grid, method_colour, ticks, Heatmap, LineChart, Scatter, Segment, Series};
