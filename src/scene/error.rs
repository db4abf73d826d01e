//! What a scene file is refused with: the field at fault and the message, and numbers as the
//! messages show them.

/// A scene that cannot be run, with the field at fault.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneError {
    pub field: String,
    pub message: String,
}

impl std::fmt::Display for SceneError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.field.as_str() {
            // toml's own text already names the key and shows the line.
            TOML_FIELD => write!(f, "scene: {}", self.message),
            field => write!(f, "scene: `{field}`: {}", self.message),
        }
    }
}

impl std::error::Error for SceneError {}

const TOML_FIELD: &str = "(toml)";
/// Characters of toml's own message shown at most.
const MAX_TOML_MESSAGE: usize = 600;

impl SceneError {
    pub fn new(field: &str, message: impl Into<String>) -> Self {
        SceneError { field: field.to_string(), message: message.into() }
    }

    pub(super) fn from_toml(e: toml::de::Error) -> Self {
        // toml's own text names the key, the line and the accepted keys or type.
        // Cut to a readable length: a 100 kB line would be echoed whole.
        let text = e.to_string();
        let text = text.trim_end();
        let message = match text.char_indices().nth(MAX_TOML_MESSAGE) {
            Some((i, _)) => format!("{}… (cut)", &text[..i]),
            None => text.to_string(),
        };
        SceneError { field: TOML_FIELD.into(), message }
    }
}

/// A number as a message shows it: plainly in the usual range, in exponent form beyond it
/// (1e300 in full is 301 digits).
pub(crate) fn num(v: f64) -> String {
    if v == 0.0 || !v.is_finite() || (1e-4..1e7).contains(&v.abs()) {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}
