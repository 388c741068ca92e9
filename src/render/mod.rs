mod plot;
pub mod series;
pub mod svg;
