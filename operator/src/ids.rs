//! Command ids: the one place a run's intervention commands are numbered.
//!
//! Ids start at 1 and grow by one per command in the order the commands are
//! answered; 0 stays free to mean "no command". A robot applies an id once,
//! so a command re-sent until acknowledged keeps the id given here.

use swarm_runtime::msg::InterventionCommand;

/// Hands out the command ids of one operator.
#[derive(Debug, Clone)]
pub struct CommandIds {
    next: u64,
}

impl Default for CommandIds {
    fn default() -> Self {
        Self { next: 1 }
    }
}

impl CommandIds {
    /// Gives `cmd` the next id.
    pub fn assign(&mut self, cmd: &mut InterventionCommand) {
        cmd.command_id = self.next;
        self.next += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ids_start_at_one_and_never_repeat() {
        let mut ids = CommandIds::default();
        let mut cmd = InterventionCommand::default();
        let got: Vec<u64> = (0..3)
            .map(|_| {
                ids.assign(&mut cmd);
                cmd.command_id
            })
            .collect();
        assert_eq!(got, [1, 2, 3]);
    }
}
