//! The rows of a run's CSV files (`events.csv`, `trajectory.csv`), read
//! whole and merged over shards in time order with a `shard` column.
//!
//! A row is kept as written, byte for byte; only its first field, the time,
//! is parsed. Rows are split as RFC 4180 says, so an event's quoted detail
//! may hold commas, quotes or line breaks.

use std::fs;
use std::io::{BufWriter, Write};
use std::path::Path;

use super::error::MergeError;

/// One row of a run's CSV file.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Row {
    /// Its time (s), the first field.
    pub t: f64,
    /// Its robot, the second field.
    pub robot: u32,
    /// The row as written, without its line end.
    pub text: String,
}

/// The rows of the CSV file at `path`, whose first line must be `header`;
/// `None` if there is no such file.
pub(super) fn read(path: &Path, header: &str) -> Result<Option<Vec<Row>>, MergeError> {
    let text = match fs::read_to_string(path) {
        Ok(text) => text,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(MergeError::io(path)(e)),
    };
    let mut records = records(&text);
    if records.next().map(|(_, r)| r) != Some(header) {
        return Err(MergeError::bad(
            path,
            format!("not a run's CSV file: its header is not {header}"),
        ));
    }
    records
        .map(|(line, text)| {
            let bad = || MergeError::bad(path, format!("line {line}: not a row of {header}"));
            let mut fields = text.splitn(3, ',');
            let t = fields.next().and_then(|t| t.parse().ok()).ok_or_else(bad)?;
            let robot = fields.next().and_then(|r| r.parse().ok()).ok_or_else(bad)?;
            if text.matches('"').count() % 2 == 1 {
                return Err(MergeError::bad(
                    path,
                    format!("line {line}: a quoted field never ends"),
                ));
            }
            Ok(Row { t, robot, text: text.to_owned() })
        })
        .collect::<Result<_, _>>()
        .map(Some)
}

/// The records of CSV `text` with the line each starts on (1-based): a
/// line break inside quotes does not end one. An unclosed quote runs to the
/// end of the text.
fn records(text: &str) -> impl Iterator<Item = (usize, &str)> {
    let (mut rest, mut line) = (text, 1);
    std::iter::from_fn(move || {
        if rest.is_empty() {
            return None;
        }
        let mut quoted = false;
        let end = rest
            .char_indices()
            .find(|&(_, c)| {
                quoted ^= c == '"';
                c == '\n' && !quoted
            })
            .map_or(rest.len(), |(i, _)| i);
        let record = rest[..end].strip_suffix('\r').unwrap_or(&rest[..end]);
        let start = line;
        line += 1 + record.matches('\n').count();
        rest = rest.get(end + 1..).unwrap_or("");
        Some((start, record))
    })
}

/// Writes `header,shard` and every row of every shard (name, rows) in time
/// order, each followed by its shard's name; rows of one time keep the
/// shards' order, then their files'.
pub(super) fn write_merged(
    path: &Path,
    header: &str,
    shards: &[(&str, &[Row])],
) -> Result<(), MergeError> {
    let mut all: Vec<(&str, &Row)> =
        shards.iter().flat_map(|(name, rows)| rows.iter().map(move |r| (*name, r))).collect();
    all.sort_by(|a, b| a.1.t.total_cmp(&b.1.t));
    let write = || -> std::io::Result<()> {
        let mut out = BufWriter::new(fs::File::create(path)?);
        writeln!(out, "{header},shard")?;
        for (shard, row) in &all {
            writeln!(out, "{},{shard}", row.text)?;
        }
        out.into_inner().map_err(std::io::IntoInnerError::into_error)?.sync_all()
    };
    write().map_err(MergeError::io(path))
}

#[cfg(test)]
mod tests {
    use super::*;

    const HEADER: &str = "t,robot,kind,detail";

    #[test]
    fn rows_keep_quoted_commas_and_line_breaks_and_merge_in_time_order() {
        let dir = tempfile::tempdir().unwrap();
        let (a, b) = (dir.path().join("a.csv"), dir.path().join("b.csv"));
        fs::write(&a, format!("{HEADER}\n1.5,1,x,\"one, two\"\n3,2,y,\"a\nb \"\"q\"\"\"\n"))
            .unwrap();
        fs::write(&b, format!("{HEADER}\r\n-0.5,0,z,\r\n1.5,3,w,\n")).unwrap();
        let (ra, rb) = (read(&a, HEADER).unwrap().unwrap(), read(&b, HEADER).unwrap().unwrap());
        assert_eq!(ra[1].text, "3,2,y,\"a\nb \"\"q\"\"\"");
        assert_eq!((rb[0].t, rb[0].robot), (-0.5, 0));
        let out = dir.path().join("merged.csv");
        write_merged(&out, HEADER, &[("west", &ra), ("east", &rb)]).unwrap();
        let merged = fs::read_to_string(&out).unwrap();
        assert_eq!(
            merged,
            format!(
                "{HEADER},shard\n-0.5,0,z,,east\n1.5,1,x,\"one, two\",west\n1.5,3,w,,east\n\
                 3,2,y,\"a\nb \"\"q\"\"\",west\n"
            )
        );
    }

    #[test]
    fn a_missing_file_is_none_and_a_bad_one_names_its_line() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("events.csv");
        assert_eq!(read(&p, HEADER).unwrap(), None);
        for (text, why) in [
            ("t,robot,x\n", "header"),
            ("t,robot,kind,detail\n1,1,a,\nnope,1,b,\n", "line 3"),
            ("t,robot,kind,detail\n1,1,a,\"open\n", "line 2: a quoted field never ends"),
        ] {
            fs::write(&p, text).unwrap();
            let e = read(&p, HEADER).unwrap_err().to_string();
            assert!(e.contains("events.csv") && e.contains(why), "{text:?}: {e}");
        }
    }
}
