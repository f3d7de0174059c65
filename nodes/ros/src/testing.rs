//! Test support: a ROS domain id of its own for every test that opens DDS, so that tests running
//! in parallel (cargo nextest runs each test in its own process; pytest workers) never see each
//! other's topics. Ids are claimed with an exclusive `flock` on a file in the temp directory and
//! held until the process exits; Python tests use the same files (tests/conftest.py).

use std::fs::File;
use std::os::fd::AsRawFd;
use std::sync::Mutex;

static HELD: Mutex<Vec<File>> = Mutex::new(Vec::new());

/// The range of domain ids handed out to tests (the DDS port mapping allows 0..=232; 0 is the
/// default users run on, so tests stay off it).
pub const TEST_DOMAINS: std::ops::RangeInclusive<u16> = 100..=232;

/// Claims a free domain id for this process (held until exit).
pub fn claim_domain() -> u16 {
    let dir = std::env::temp_dir();
    let start = (std::process::id() % 133) as u16;
    for k in 0..133u16 {
        let id = TEST_DOMAINS.start() + (start + k) % 133;
        let path = dir.join(format!("morphwing-ros-domain-{id}.lock"));
        let Ok(f) = File::options()
            .create(true)
            .truncate(false)
            .write(true)
            .open(&path)
        else {
            continue;
        };
        // SAFETY: flock on a valid, owned file descriptor.
        let r = unsafe { libc::flock(f.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) };
        if r == 0 {
            if let Ok(mut g) = HELD.lock() {
                g.push(f);
            }
            return id;
        }
    }
    panic!("no free ROS domain id in {TEST_DOMAINS:?}: too many tests hold one");
}
