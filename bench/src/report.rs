//! How every benchmark hands out its report: pretty JSON to the `--json`
//! file if given (the runtime's one JSON writer), and a markdown table on
//! stdout.

use std::io::Write as _;

use serde::Serialize;
use swarm_runtime::json::write_json;

use crate::error::BenchError;

/// Writes `report` as pretty JSON to `json` if given, then its markdown
/// `table` to stdout.
pub fn publish(
    report: &impl Serialize,
    json: Option<&std::path::Path>,
    table: &str,
) -> Result<(), BenchError> {
    if let Some(path) = json {
        write_json(path, report)?;
    }
    std::io::stdout().lock().write_all(table.as_bytes())?;
    Ok(())
}
