//! Named choices of the command line: a closed set of values (a path, a
//! leg, a role) that the `swarm` binary offers as possible values with their
//! help, without this crate depending on a command-line parser.

/// A closed set of named values that a command line chooses from; the CLI
/// lists them with their help.
pub trait Choice: Copy + Send + Sync + 'static {
    /// Every value, in the order the help lists them.
    const ALL: &'static [Self];
    /// The name on the command line, in tables, JSON and file names.
    fn name(self) -> &'static str;
    /// One line of help.
    fn about(self) -> &'static str;
}
