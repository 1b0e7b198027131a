//! The presets: the scene files of `scenes/`, embedded in the library.

/// A built-in scene.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Preset {
    /// The name (`--preset NAME`).
    pub name: &'static str,
    /// The scene file's text.
    pub text: &'static str,
}

macro_rules! presets {
    ($($name:literal),* $(,)?) => {
        /// Every preset; the first is the default.
        pub const PRESETS: &[Preset] = &[
            $(Preset { name: $name, text: include_str!(concat!("../../../../scenes/", $name, ".toml")) },)*
        ];
    };
}

presets!(
    "dam-break-2d",
    "dam-break-3d",
    "dam-break-dfsph-2d",
    "dam-break-dfsph-3d",
    "double-dam-break-2d",
    "drop-into-pool-2d",
    "drop-into-pool-3d",
    "floating-boxes-2d",
    "fountain-2d",
    "hydrostatic-tank-2d",
    "hydrostatic-tank-3d",
    "dam-break-obstacle-3d",
    "dam-break-ramp-2d",
    "seed-exact-2d",
    "square-droplet-2d",
);

/// The default preset's name.
pub const DEFAULT_PRESET: &str = "dam-break-2d";

/// The preset called `name`.
pub fn preset(name: &str) -> Option<&'static Preset> {
    PRESETS.iter().find(|p| p.name == name)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::file::SceneFile;

    #[test]
    fn every_preset_parses_and_describes_itself() {
        assert!(preset(DEFAULT_PRESET).is_some());
        for p in PRESETS {
            let file = SceneFile::parse(p.name, p.text, &[]).unwrap_or_else(|e| panic!("{e}"));
            assert!(!file.description.is_empty(), "{}", p.name);
            assert_eq!(p.name.ends_with("3d"), file.dimension == 3, "{}", p.name);
        }
    }
}
