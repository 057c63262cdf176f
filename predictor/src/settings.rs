//! What `posebench run --predictor ID` tells a predictor besides its id: a model folder and
//! `KEY=VALUE` settings of its configuration, applied through the configuration's serde form.

use std::path::PathBuf;

/// Settings for [`crate::Entry::configure`].
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Settings {
    /// A trained model's folder, for predictors that load one (`--flow-model`).
    pub model_dir: Option<PathBuf>,
    /// `KEY=VALUE` settings, applied in order (`--flow-set`, `--geometric-set`).
    pub set: Vec<String>,
}

impl Settings {
    /// Whether nothing is set (the registry's plain `build` applies).
    pub fn is_empty(&self) -> bool {
        self.model_dir.is_none() && self.set.is_empty()
    }
}

/// `value` with one field changed by `KEY=VALUE` (the value parsed as JSON, else taken as a string),
/// through its serde form: an unknown key or a bad value is an error naming `flag`, key and value.
pub fn set_field<T: serde::Serialize + serde::de::DeserializeOwned>(
    flag: &str,
    value: &T,
    kv: &str,
) -> Result<T, String> {
    let (key, raw) = kv.split_once('=').ok_or_else(|| format!("{flag} {kv:?}: expected KEY=VALUE"))?;
    let mut json = serde_json::to_value(value).map_err(|e| format!("{flag} {kv:?}: {e}"))?;
    let fields = json.as_object().map(|o| o.keys().cloned().collect::<Vec<_>>()).unwrap_or_default();
    if !fields.iter().any(|f| f == key) {
        return Err(format!("{flag} {kv:?}: no field `{key}` (one of {})", fields.join(", ")));
    }
    json[key] = serde_json::from_str(raw).unwrap_or_else(|_| serde_json::Value::String(raw.to_owned()));
    serde_json::from_value(json).map_err(|e| format!("{flag} {kv:?}: {e}"))
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use super::*;
    use crate::fit::Support;
    use crate::geometric::Geometric;

    #[test]
    fn set_field_changes_one_field_and_names_what_is_wrong() {
        let g = set_field("--geometric-set", &Geometric::default(), "max_tilt_deg=25").unwrap();
        let g = set_field("--geometric-set", &g, "support=largest").unwrap();
        assert_eq!((g.max_tilt_deg, g.support), (25.0, Support::Largest));
        assert_eq!(
            Geometric { max_tilt_deg: 0.0, support: Support::Highest, ..g.clone() },
            Geometric::default()
        );
        let e = set_field("--geometric-set", &g, "tilt=3").unwrap_err();
        assert!(e.contains("--geometric-set") && e.contains("`tilt`") && e.contains("max_tilt_deg"), "{e}");
        let e = set_field("--geometric-set", &g, "support=lowest").unwrap_err();
        assert!(e.contains("support=lowest") && e.contains("highest"), "{e}");
        let e = set_field("--geometric-set", &g, "ring_px=-2").unwrap_err();
        assert!(e.contains("ring_px=-2"), "{e}");
        let e = set_field("--geometric-set", &g, "refine").unwrap_err();
        assert!(e.contains("KEY=VALUE"), "{e}");
    }
}
