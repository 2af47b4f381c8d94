//! Reading the project's TOML files (scenarios, deployment manifests) so an
//! error names the field it is about, with its line: `robots[0].start
//! (line 33): invalid length 3`, never a bare message.

use serde::de::DeserializeOwned;

/// `text` as a `T`, or the field (path and line, or the line alone) and
/// the message of the first error.
pub(crate) fn from_toml<T: DeserializeOwned>(text: &str) -> Result<T, (String, String)> {
    let de = toml::Deserializer::parse(text)
        .map_err(|e| (line_of(text, e.span()), e.message().to_string()))?;
    serde_path_to_error::deserialize(de).map_err(|e| {
        let path = e.path().to_string();
        let inner = e.into_inner();
        let line = line_of(text, inner.span());
        let field = match (path.as_str(), line.is_empty()) {
            (".", _) => line,
            (_, true) => path,
            (_, false) => format!("{path} ({line})"),
        };
        (field, inner.message().replace('\n', " "))
    })
}

fn line_of(text: &str, span: Option<std::ops::Range<usize>>) -> String {
    span.map(|s| {
        let line = text[..s.start.min(text.len())].matches('\n').count() + 1;
        format!("line {line}")
    })
    .unwrap_or_default()
}
