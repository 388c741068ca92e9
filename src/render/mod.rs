pub mod series;
pub mod svg;
