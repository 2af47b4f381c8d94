//! File descriptors: iceoryx2 keeps one per connection and shared-memory
//! segment, so a large swarm needs more than the usual soft limit, and
//! running out shows up only as an internal iceoryx2 failure.

/// Raises the soft limit of open file descriptors to the hard limit and
/// returns the new soft limit. A robot process needs ~400 descriptors at 64
/// robots (iceoryx2 keeps one per connection and shared-memory segment) and
/// the usual soft limit of 1024 runs out before ~170 robots. Call it once at
/// process start, before [`Bus::open`](super::Bus::open).
pub fn raise_fd_limit() -> std::io::Result<u64> {
    use nix::sys::resource::{Resource, getrlimit, setrlimit};
    let (soft, hard) = getrlimit(Resource::RLIMIT_NOFILE).map_err(std::io::Error::from)?;
    if soft >= hard {
        return Ok(soft);
    }
    // Linux refuses limits above fs.nr_open even when the hard limit is
    // "unlimited".
    let cap = std::fs::read_to_string("/proc/sys/fs/nr_open")
        .ok()
        .and_then(|s| s.trim().parse::<u64>().ok())
        .unwrap_or(hard);
    let target = hard.min(cap).max(soft);
    setrlimit(Resource::RLIMIT_NOFILE, target, hard).map_err(std::io::Error::from)?;
    Ok(target)
}

/// " (N of M file descriptors in use: ...)" when the process is close to
/// its descriptor limit: iceoryx2 reports running out of them only as an
/// internal failure.
pub(super) fn fd_hint() -> String {
    let Ok((soft, _)) = nix::sys::resource::getrlimit(nix::sys::resource::Resource::RLIMIT_NOFILE)
    else {
        return String::new();
    };
    let advice = "call bus::raise_fd_limit() at start or raise `ulimit -n`";
    match std::fs::read_dir("/proc/self/fd") {
        Ok(dir) => {
            let open = dir.count() as u64;
            if soft > 0 && open * 10 >= soft * 9 {
                format!(" ({open} of {soft} file descriptors in use: {advice})")
            } else {
                String::new()
            }
        }
        // Listing needs a descriptor itself.
        Err(e) if e.raw_os_error() == Some(nix::libc::EMFILE) => {
            format!(" (all {soft} file descriptors in use: {advice})")
        }
        Err(_) => String::new(),
    }
}
