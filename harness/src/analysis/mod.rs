//! Looking at scenes and sensors rather than predictors: how objects rest ([`poses`], `posebench
//! poses`) and how well the sensor models see ([`sensor_stats`], `posebench sensors`).

pub mod poses;
pub mod sensor_stats;
