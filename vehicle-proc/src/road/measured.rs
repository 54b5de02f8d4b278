//! Measured road profiles: CSV `x_m,left_m[,right_m]`, piecewise linear,
//! with an optional moving-average tyre envelope.

use std::path::Path;

use super::{track_of, Road, RoadError};

/// A measured profile: piecewise-linear between the given points.
#[derive(Clone, Debug, PartialEq)]
pub struct MeasuredProfile {
    /// Stations, m, strictly increasing.
    pub x: Vec<f64>,
    /// Elevations per track (the right track equals the left one if the file has one column).
    pub tracks: [Vec<f64>; 2],
}

impl MeasuredProfile {
    /// Parses CSV text `x_m,left_m[,right_m]` (a header line and `#` comments are skipped).
    pub fn parse(text: &str, name: &str) -> Result<Self, RoadError> {
        let err = |message: String| RoadError::File {
            path: name.to_owned(),
            message,
        };
        let mut x = Vec::new();
        let mut l = Vec::new();
        let mut r = Vec::new();
        let mut columns = None;
        for (lineno, line) in text.lines().enumerate() {
            let line = line.trim();
            if line.is_empty() || line.starts_with('#') {
                continue;
            }
            let fields: Vec<&str> = line.split(',').map(str::trim).collect();
            let nums: Result<Vec<f64>, _> = fields.iter().map(|f| f.parse::<f64>()).collect();
            let Ok(nums) = nums else {
                if x.is_empty() {
                    continue; // header
                }
                return Err(err(format!(
                    "line {}: not a number in `{line}`",
                    lineno + 1
                )));
            };
            if !(2..=3).contains(&nums.len()) {
                return Err(err(format!(
                    "line {}: expected x_m,left_m[,right_m], found {} columns",
                    lineno + 1,
                    nums.len()
                )));
            }
            if *columns.get_or_insert(nums.len()) != nums.len() {
                return Err(err(format!("line {}: column count changes", lineno + 1)));
            }
            if nums.iter().any(|v| !v.is_finite()) {
                return Err(err(format!("line {}: non-finite value", lineno + 1)));
            }
            if let Some(&last) = x.last() {
                if nums[0] <= last {
                    return Err(err(format!(
                        "line {}: x_m must increase strictly ({} after {last})",
                        lineno + 1,
                        nums[0]
                    )));
                }
            }
            x.push(nums[0]);
            l.push(nums[1]);
            r.push(*nums.get(2).unwrap_or(&nums[1]));
        }
        if x.len() < 2 {
            return Err(err("needs at least two rows of x_m,left_m[,right_m]".into()));
        }
        Ok(Self { x, tracks: [l, r] })
    }

    /// Reads and parses a CSV file.
    pub fn read(path: &Path) -> Result<Self, RoadError> {
        let name = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| RoadError::File {
            path: name.clone(),
            message: e.to_string(),
        })?;
        Self::parse(&text, &name)
    }

    /// Moving-average tyre-envelope filter of length `len` m: each station's
    /// elevation becomes the mean of the piecewise-linear profile over
    /// `[x − len/2, x + len/2]` (clipped at the ends).
    #[must_use]
    pub fn enveloped(&self, len: f64) -> Self {
        if len <= 0.0 {
            return self.clone();
        }
        let n = self.x.len();
        let mut tracks = [Vec::with_capacity(n), Vec::with_capacity(n)];
        for t in 0..2 {
            // Cumulative trapezoid integral at the stations.
            let y = &self.tracks[t];
            let mut cum = vec![0.0; n];
            for k in 1..n {
                cum[k] = cum[k - 1] + 0.5 * (y[k] + y[k - 1]) * (self.x[k] - self.x[k - 1]);
            }
            let integral = |xq: f64| -> f64 {
                let xq = xq.clamp(self.x[0], self.x[n - 1]);
                let k = self.x.partition_point(|&v| v <= xq).clamp(1, n - 1) - 1;
                let h = xq - self.x[k];
                let slope = (y[k + 1] - y[k]) / (self.x[k + 1] - self.x[k]);
                cum[k] + y[k] * h + 0.5 * slope * h * h
            };
            for k in 0..n {
                let a = (self.x[k] - len / 2.0).max(self.x[0]);
                let b = (self.x[k] + len / 2.0).min(self.x[n - 1]);
                tracks[t].push(if b > a {
                    (integral(b) - integral(a)) / (b - a)
                } else {
                    y[k]
                });
            }
        }
        Self {
            x: self.x.clone(),
            tracks,
        }
    }
}

impl Road for MeasuredProfile {
    fn elevation_and_slope(&self, x_m: f64, y_m: f64) -> (f64, f64) {
        let y = &self.tracks[track_of(y_m)];
        let n = self.x.len();
        let k = self.x.partition_point(|&v| v <= x_m).clamp(1, n - 1) - 1;
        let slope = (y[k + 1] - y[k]) / (self.x[k + 1] - self.x[k]);
        // Beyond the ends the profile is held at the end value (checked to
        // cover the path when the road is built).
        if x_m <= self.x[0] {
            return (y[0], 0.0);
        }
        if x_m >= self.x[n - 1] {
            return (y[n - 1], 0.0);
        }
        (y[k] + slope * (x_m - self.x[k]), slope)
    }
}
