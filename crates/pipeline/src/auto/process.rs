//! Print processes: what a layer height and a lateral resolution can reproduce.
//!
//! Defaults are typical machine settings, and the warnings follow the study's build tests:
//! textures about 1 mm high printed well on FFF (0.2 mm layers) and SLS (0.1 mm layers), 0.5 mm
//! textures needed PolyJet (0.016 mm layers).

use std::fmt;
use std::str::FromStr;

use serde::Serialize;
use solidtex_mesh::params::{InvalidParam, Validate, check_positive, parse_name};

/// A family of print processes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Process {
    /// Fused filament fabrication: 0.2 mm layers, 0.4 mm nozzle.
    Fff,
    /// Selective laser sintering: 0.1 mm layers, 0.3 mm effective laser spot.
    Sls,
    /// Material jetting (PolyJet): 0.016 mm layers, 0.042 mm voxels (600 dpi).
    Polyjet,
    /// Stereolithography: 0.05 mm layers, 0.14 mm laser spot.
    Sla,
}

impl Process {
    /// Every process, in the order of [`Process::NAMES`].
    pub const ALL: [Process; 4] = [Process::Fff, Process::Sls, Process::Polyjet, Process::Sla];
    /// Command-line names.
    pub const NAMES: [&'static str; 4] = ["fff", "sls", "polyjet", "sla"];

    /// The command-line name.
    pub fn name(self) -> &'static str {
        Self::NAMES[Self::ALL.iter().position(|&p| p == self).unwrap_or(0)]
    }

    /// What the lateral resolution is called for this process.
    pub fn lateral_name(self) -> &'static str {
        match self {
            Process::Fff => "nozzle width",
            Process::Sls | Process::Sla => "laser spot",
            Process::Polyjet => "voxel width",
        }
    }

    /// The default settings.
    pub fn profile(self) -> ProcessProfile {
        let (layer_height, lateral_resolution) = match self {
            Process::Fff => (0.2, 0.4),
            Process::Sls => (0.1, 0.3),
            Process::Polyjet => (0.016, 0.042),
            Process::Sla => (0.05, 0.14),
        };
        ProcessProfile {
            process: self,
            layer_height,
            lateral_resolution,
        }
    }
}

impl fmt::Display for Process {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Process {
    type Err = InvalidParam;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        parse_name(s, &Self::NAMES, &Self::ALL, "process")
    }
}

/// A process with its settings (mm).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ProcessProfile {
    /// The process family.
    pub process: Process,
    /// Layer height (mm), `(0, 2]`.
    pub layer_height: f64,
    /// Narrowest line the process lays down (mm), `(0, 5]`: the nozzle width for FFF, the laser
    /// spot for SLS and SLA, the voxel width for PolyJet.
    pub lateral_resolution: f64,
}

impl Validate for ProcessProfile {
    fn validate(&self) -> Result<(), InvalidParam> {
        check_positive("layer_height", self.layer_height, 2.0, "mm")?;
        check_positive("lateral_resolution", self.lateral_resolution, 5.0, "mm")
    }
}

impl ProcessProfile {
    /// Features narrower than this many lateral resolutions blur (a line needs neighbours).
    pub const MIN_FEATURE_WIDTHS: f64 = 2.0;

    /// What this process will not reproduce of a texture with this smallest lateral feature and
    /// peak-to-valley relief (mm).
    pub fn warnings(&self, smallest_feature: f64, relief: f64) -> Vec<String> {
        let mut out = Vec::new();
        let min_feature = Self::MIN_FEATURE_WIDTHS * self.lateral_resolution;
        if smallest_feature < min_feature {
            out.push(format!(
                "the texture's smallest feature ({} mm) is finer than 2 {}s \
                 ({min_feature:.3} mm) of {}: it will print blurred or not at all; use a larger \
                 pattern or a finer process",
                super::mm(smallest_feature),
                self.process.lateral_name(),
                self.process.name().to_uppercase()
            ));
        }
        if relief < self.layer_height {
            out.push(format!(
                "the texture's relief ({relief:.3} mm) is less than one layer ({} mm): on faces \
                 facing up or down it will vanish into the layer steps; use a deeper texture or \
                 thinner layers",
                self.layer_height
            ));
        }
        out
    }
}
