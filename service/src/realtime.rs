//! The real-time knobs of the programs (feature `cli`, Linux): `--cpu N` (CPU
//! affinity), `--rt-priority P` (SCHED_FIFO at priority P) and `--mlockall` (every
//! page of the process locked in memory, present and future), declared once as
//! [`RealtimeArgs`] and flattened into `pendubot-adrc-service` and `service-bench`.
//!
//! [`RealtimeArgs::apply`] applies them to the calling thread (affinity, policy) and
//! the process (memory), and must be called before any other thread is started: the
//! threads a thread starts, and the processes it spawns, inherit its affinity and its
//! scheduling policy (a lock of memory is not inherited: a child given `--mlockall`
//! takes it itself). What the machine refuses is a [`RealtimeError`] that names the
//! flag, the kernel's answer (errno) and what it would take.
//!
//! What each knob buys on the development VM is measured in BENCHMARKS.md, "Real-time
//! knobs".

use std::fmt;

use clap::Args;
use thiserror::Error;

/// The real-time flags: `--cpu`, `--rt-priority`, `--mlockall`. None is on by default.
// `about = None`: this comment is not the about of a program that flattens them.
#[derive(Debug, Clone, Default, PartialEq, Eq, Args)]
#[command(about = None, long_about = None)]
pub struct RealtimeArgs {
    /// Pin the process's threads (and the processes it starts) to CPU N (one of the
    /// CPUs this process may run on, see `taskset -p $$`).
    #[arg(long, value_name = "N")]
    pub cpu: Option<usize>,
    /// Run the process's threads under SCHED_FIFO at priority P (1 to 99; needs
    /// root, CAP_SYS_NICE or an RLIMIT_RTPRIO of at least P).
    #[arg(long, value_name = "P", allow_hyphen_values = true, value_parser = parse_rt_priority)]
    pub rt_priority: Option<u8>,
    /// Lock every page of the process in memory, present and future
    /// (mlockall(MCL_CURRENT | MCL_FUTURE); needs root, CAP_IPC_LOCK or a large
    /// enough RLIMIT_MEMLOCK).
    #[arg(long)]
    pub mlockall: bool,
}

/// The lowest SCHED_FIFO priority `--rt-priority` takes.
pub const MIN_RT_PRIORITY: u8 = 1;
/// The highest SCHED_FIFO priority `--rt-priority` takes.
pub const MAX_RT_PRIORITY: u8 = 99;

/// Reads `--rt-priority`: a whole number from 1 to 99 (Linux's SCHED_FIFO range), or
/// why not (a clap `value_parser`).
pub fn parse_rt_priority(text: &str) -> Result<u8, String> {
    let range = format!("from {MIN_RT_PRIORITY} to {MAX_RT_PRIORITY}");
    let value: i128 = text
        .trim()
        .parse()
        .map_err(|_| format!("must be a SCHED_FIFO priority, a whole number {range}, got {text:?}"))?;
    u8::try_from(value)
        .ok()
        .filter(|p| (MIN_RT_PRIORITY..=MAX_RT_PRIORITY).contains(p))
        .ok_or_else(|| format!("must be a SCHED_FIFO priority {range}, got {value}"))
}

/// What [`RealtimeArgs::apply`] applied; its `Display` is one line for the log
/// (`CPU 0, SCHED_FIFO priority 10, memory locked (mlockall)`, or `none`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Applied {
    /// The CPU the calling thread is pinned to.
    pub cpu: Option<usize>,
    /// The SCHED_FIFO priority of the calling thread.
    pub rt_priority: Option<u8>,
    /// Whether the process's memory is locked.
    pub mlockall: bool,
}

impl Applied {
    /// Whether nothing was applied (no flag given).
    pub fn is_empty(&self) -> bool {
        *self == Applied::default()
    }
}

impl fmt::Display for Applied {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mut parts = Vec::new();
        if let Some(cpu) = self.cpu {
            parts.push(format!("CPU {cpu}"));
        }
        if let Some(p) = self.rt_priority {
            parts.push(format!("SCHED_FIFO priority {p}"));
        }
        if self.mlockall {
            parts.push("memory locked (mlockall)".to_owned());
        }
        if parts.is_empty() {
            f.write_str("none")
        } else {
            f.write_str(&parts.join(", "))
        }
    }
}

/// An error number as the kernel answered it; `Display` gives its name and its text
/// (`EPERM (Operation not permitted)`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Errno(pub i32);

impl Errno {
    /// The calling thread's `errno`, just after a failed call.
    fn last() -> Errno {
        Errno(std::io::Error::last_os_error().raw_os_error().unwrap_or(0))
    }

    /// The symbolic name of the numbers these calls answer, if it is one of them.
    pub fn name(self) -> Option<&'static str> {
        Some(match self.0 {
            libc::EPERM => "EPERM",
            libc::ESRCH => "ESRCH",
            libc::EAGAIN => "EAGAIN",
            libc::ENOMEM => "ENOMEM",
            libc::EFAULT => "EFAULT",
            libc::EINVAL => "EINVAL",
            libc::ENOSYS => "ENOSYS",
            _ => return None,
        })
    }
}

impl fmt::Display for Errno {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let text = std::io::Error::from_raw_os_error(self.0).to_string();
        // std's text ends with " (os error N)": the name says it already.
        let text = text.split(" (os error").next().unwrap_or(&text);
        match self.name() {
            Some(name) => write!(f, "{name} ({text})"),
            None => write!(f, "errno {} ({text})", self.0),
        }
    }
}

/// A knob the machine refused: the flag, the kernel's answer and what it would take.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum RealtimeError {
    /// `--cpu N`: no such CPU, or not one this process may run on.
    #[error("--cpu {cpu}: {detail}")]
    Cpu {
        /// The CPU asked for.
        cpu: usize,
        /// The kernel's answer (none: refused before asking, see `detail`).
        errno: Option<Errno>,
        /// What happened, with the CPUs this process may run on.
        detail: String,
    },
    /// `--rt-priority P`: SCHED_FIFO refused.
    #[error("--rt-priority {priority}: {detail}")]
    RtPriority {
        /// The priority asked for.
        priority: u8,
        /// The kernel's answer.
        errno: Errno,
        /// What happened and what it would take.
        detail: String,
    },
    /// `--mlockall`: the memory could not be locked.
    #[error("--mlockall: {detail}")]
    Mlockall {
        /// The kernel's answer.
        errno: Errno,
        /// What happened, with the limit.
        detail: String,
    },
    /// `--busy-poll` with `--rt-priority` and `--cpu`: a livelock, refused.
    #[error(
        "--busy-poll with --rt-priority {priority} and --cpu {cpu}: a thread that spins under \
         SCHED_FIFO never lets the other threads pinned to CPU {cpu} run (this process's own, its \
         peer's): it would hang; drop --busy-poll, --rt-priority or --cpu"
    )]
    SpinningOnOneCpu {
        /// The CPU.
        cpu: usize,
        /// The SCHED_FIFO priority.
        priority: u8,
    },
}

impl RealtimeArgs {
    /// Applies the knobs given, in the order `--cpu`, `--rt-priority`, `--mlockall`,
    /// to the calling thread and the process; call it first, before any thread is
    /// started (they inherit the affinity and the policy). On an error the knobs
    /// before it stay applied: the programs end on it.
    pub fn apply(&self) -> Result<Applied, RealtimeError> {
        let mut applied = Applied::default();
        if let Some(cpu) = self.cpu {
            pin_to_cpu(cpu)?;
            applied.cpu = Some(cpu);
        }
        if let Some(priority) = self.rt_priority {
            set_fifo(priority)?;
            applied.rt_priority = Some(priority);
        }
        if self.mlockall {
            lock_memory()?;
            applied.mlockall = true;
        }
        Ok(applied)
    }

    /// Refuses a program's busy-polling under SCHED_FIFO on one CPU: a spinning
    /// SCHED_FIFO thread is never preempted by the threads of its own priority on its
    /// CPU, so the thread it waits for (or the one that would stop it) never runs.
    /// Measured: `service-bench --busy-poll --cpu 0 --rt-priority 50` hung.
    pub fn check_busy_poll(&self, busy_poll: bool) -> Result<(), RealtimeError> {
        match (busy_poll, self.cpu, self.rt_priority) {
            (true, Some(cpu), Some(priority)) => Err(RealtimeError::SpinningOnOneCpu { cpu, priority }),
            _ => Ok(()),
        }
    }

    /// These flags as arguments for a child program that takes them too (the
    /// affinity and the policy are inherited anyway; a lock of memory is not).
    pub fn to_args(&self) -> Vec<String> {
        let mut args = Vec::new();
        if let Some(cpu) = self.cpu {
            args.extend(["--cpu".to_owned(), cpu.to_string()]);
        }
        if let Some(p) = self.rt_priority {
            args.extend(["--rt-priority".to_owned(), p.to_string()]);
        }
        if self.mlockall {
            args.push("--mlockall".to_owned());
        }
        args
    }
}

/// How many CPUs a `cpu_set_t` holds (1024 with glibc).
fn cpu_set_capacity() -> usize {
    8 * std::mem::size_of::<libc::cpu_set_t>()
}

/// The CPUs the calling thread may run on (sched_getaffinity), in increasing order.
pub fn allowed_cpus() -> Result<Vec<usize>, Errno> {
    // SAFETY: a zeroed cpu_set_t is a valid empty set; sched_getaffinity writes at
    // most size_of::<cpu_set_t>() bytes into it, for the calling thread (pid 0).
    let set = unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        if libc::sched_getaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &mut set) != 0 {
            return Err(Errno::last());
        }
        set
    };
    // SAFETY: CPU_ISSET only reads the set, at indices below its capacity.
    Ok((0..cpu_set_capacity())
        .filter(|&c| unsafe { libc::CPU_ISSET(c, &set) })
        .collect())
}

/// A list of CPUs as the kernel writes one (`0-3,6`).
pub fn cpu_list(cpus: &[usize]) -> String {
    let mut parts: Vec<String> = Vec::new();
    let mut i = 0;
    while i < cpus.len() {
        let start = cpus[i];
        while i + 1 < cpus.len() && cpus[i + 1] == cpus[i] + 1 {
            i += 1;
        }
        let end = cpus[i];
        parts.push(if start == end {
            format!("{start}")
        } else {
            format!("{start}-{end}")
        });
        i += 1;
    }
    if parts.is_empty() {
        "none".to_owned()
    } else {
        parts.join(",")
    }
}

/// `allowed_cpus` for an error message.
fn allowed_words() -> String {
    match allowed_cpus() {
        Ok(cpus) => format!("this process may run on CPUs {}", cpu_list(&cpus)),
        Err(e) => format!("the CPUs this process may run on are unknown (sched_getaffinity: {e})"),
    }
}

/// `--cpu`: the calling thread on `cpu` only.
fn pin_to_cpu(cpu: usize) -> Result<(), RealtimeError> {
    if cpu >= cpu_set_capacity() {
        return Err(RealtimeError::Cpu {
            cpu,
            errno: None,
            detail: format!(
                "no such CPU (a CPU set holds CPUs 0 to {}); {}",
                cpu_set_capacity() - 1,
                allowed_words()
            ),
        });
    }
    // SAFETY: a zeroed cpu_set_t is a valid empty set; CPU_SET writes one bit below
    // its capacity (checked above); sched_setaffinity reads the set and changes only
    // the calling thread (pid 0).
    let rc = unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        libc::CPU_SET(cpu, &mut set);
        libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set)
    };
    if rc == 0 {
        return Ok(());
    }
    let errno = Errno::last();
    let why = if errno.0 == libc::EINVAL {
        format!("CPU {cpu} does not exist or is not in this process's allowed set")
    } else {
        "sched_setaffinity failed".to_owned()
    };
    Err(RealtimeError::Cpu {
        cpu,
        errno: Some(errno),
        detail: format!("the kernel answered {errno}: {why}; {}", allowed_words()),
    })
}

/// A resource limit's soft value, `None` for unlimited (or unknown).
fn soft_limit(resource: libc::__rlimit_resource_t) -> Option<u64> {
    let mut limit = libc::rlimit {
        rlim_cur: 0,
        rlim_max: 0,
    };
    // SAFETY: getrlimit writes one rlimit into `limit`, which lives on this frame.
    let rc = unsafe { libc::getrlimit(resource, &mut limit) };
    (rc == 0 && limit.rlim_cur != libc::RLIM_INFINITY).then_some(limit.rlim_cur)
}

/// Whether the calling process runs as root (effective user id 0).
fn is_root() -> bool {
    // SAFETY: geteuid has no preconditions and cannot fail.
    unsafe { libc::geteuid() == 0 }
}

/// `--rt-priority`: the calling thread under SCHED_FIFO at `priority`.
fn set_fifo(priority: u8) -> Result<(), RealtimeError> {
    let param = libc::sched_param {
        sched_priority: libc::c_int::from(priority),
    };
    // SAFETY: sched_setscheduler reads `param`, which lives on this frame, and
    // changes only the calling thread (pid 0).
    let rc = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) };
    if rc == 0 {
        return Ok(());
    }
    let errno = Errno::last();
    let detail = if errno.0 == libc::EPERM {
        let rtprio = soft_limit(libc::RLIMIT_RTPRIO).map_or("unlimited".to_owned(), |l| l.to_string());
        let mut words = format!(
            "the kernel answered {errno} to SCHED_FIFO at priority {priority}: needs root or \
             CAP_SYS_NICE (or an RLIMIT_RTPRIO of at least {priority}; this process's is {rtprio})"
        );
        if is_root() {
            words.push_str(
                "; this process is root: a container without CAP_SYS_NICE or a cgroup \
                 without real-time runtime (cpu.rt_runtime_us = 0) refuses it too",
            );
        }
        words
    } else {
        // SAFETY: these two only read their argument.
        let (min, max) = unsafe {
            (
                libc::sched_get_priority_min(libc::SCHED_FIFO),
                libc::sched_get_priority_max(libc::SCHED_FIFO),
            )
        };
        format!(
            "the kernel answered {errno} to SCHED_FIFO at priority {priority} (its SCHED_FIFO \
             priorities: {min} to {max})"
        )
    };
    Err(RealtimeError::RtPriority {
        priority,
        errno,
        detail,
    })
}

/// The process's mapped memory (VmSize of /proc/self/status), in KiB.
fn mapped_kib() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmSize:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

/// `--mlockall`: every page of the process locked, present and future.
fn lock_memory() -> Result<(), RealtimeError> {
    // SAFETY: mlockall takes flags only; it changes how the kernel pages this process,
    // not its memory's contents.
    let rc = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) };
    if rc == 0 {
        return Ok(());
    }
    let errno = Errno::last();
    let limit = match soft_limit(libc::RLIMIT_MEMLOCK) {
        None => "unlimited".to_owned(),
        Some(bytes) => format!("{} KiB", bytes / 1024),
    };
    let mapped = mapped_kib().map_or(String::new(), |k| format!(" (this process maps {k} KiB)"));
    let detail = match errno.0 {
        libc::ENOMEM | libc::EPERM => format!(
            "the kernel answered {errno}: locking all of this process's memory{mapped} needs \
             root or CAP_IPC_LOCK, or an RLIMIT_MEMLOCK above it (this process's is {limit}; \
             `ulimit -l`, systemd's LimitMEMLOCK=)"
        ),
        _ => format!(
            "the kernel answered {errno} to mlockall(MCL_CURRENT | MCL_FUTURE) (RLIMIT_MEMLOCK \
             {limit}){mapped}"
        ),
    };
    Err(RealtimeError::Mlockall { errno, detail })
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Debug, Parser)]
    struct Program {
        #[command(flatten)]
        realtime: RealtimeArgs,
    }

    fn parse(args: &[&str]) -> Result<RealtimeArgs, String> {
        Program::try_parse_from(std::iter::once("p").chain(args.iter().copied()))
            .map(|p| p.realtime)
            .map_err(|e| e.to_string())
    }

    #[test]
    fn the_flags_parse() {
        assert_eq!(parse(&[]).unwrap(), RealtimeArgs::default());
        let all = parse(&["--cpu", "1", "--rt-priority", "10", "--mlockall"]).unwrap();
        assert_eq!(
            all,
            RealtimeArgs {
                cpu: Some(1),
                rt_priority: Some(10),
                mlockall: true
            }
        );
        assert_eq!(all.to_args(), ["--cpu", "1", "--rt-priority", "10", "--mlockall"]);
        for p in ["1", "99", " 50 "] {
            assert!(parse(&["--rt-priority", p]).is_ok(), "{p}");
        }
        assert!(parse(&["--cpu", "-1"]).is_err());
    }

    #[test]
    fn priorities_outside_1_to_99_are_refused() {
        for bad in [
            "0",
            "100",
            "-1",
            "256",
            "1000000000000000000000",
            "1.5",
            "",
            "high",
        ] {
            let e = parse(&["--rt-priority", bad]).unwrap_err();
            assert!(e.contains("'--rt-priority <P>'"), "{bad}: {e}");
            assert!(e.contains("must be a SCHED_FIFO priority"), "{bad}: {e}");
            assert!(e.contains("from 1 to 99"), "{bad}: {e}");
        }
        assert_eq!(
            parse_rt_priority("100").unwrap_err(),
            "must be a SCHED_FIFO priority from 1 to 99, got 100"
        );
        assert_eq!(
            parse_rt_priority("0").unwrap_err(),
            "must be a SCHED_FIFO priority from 1 to 99, got 0"
        );
    }

    #[test]
    fn nothing_given_applies_nothing() {
        let applied = RealtimeArgs::default().apply().unwrap();
        assert!(applied.is_empty());
        assert_eq!(applied.to_string(), "none");
        let all = Applied {
            cpu: Some(0),
            rt_priority: Some(10),
            mlockall: true,
        };
        assert_eq!(
            all.to_string(),
            "CPU 0, SCHED_FIFO priority 10, memory locked (mlockall)"
        );
    }

    #[test]
    fn cpu_0_pins_the_thread() {
        // On a thread of its own, so that no other test's thread is pinned.
        let (allowed_before, applied, allowed_after) = std::thread::spawn(|| {
            let before = allowed_cpus().unwrap();
            let args = RealtimeArgs {
                cpu: Some(before[0]),
                ..RealtimeArgs::default()
            };
            let applied = args.apply().unwrap();
            (before, applied, allowed_cpus().unwrap())
        })
        .join()
        .unwrap();
        // CPU 0 wherever the tests are not confined to other CPUs.
        let cpu = allowed_before[0];
        assert_eq!(applied.cpu, Some(cpu));
        assert_eq!(applied.to_string(), format!("CPU {cpu}"));
        assert_eq!(allowed_after, [cpu]);
    }

    #[test]
    fn a_cpu_beyond_the_machine_is_refused_with_the_flag_named() {
        let allowed = allowed_cpus().unwrap();
        let list = cpu_list(&allowed);
        // Beyond what a CPU set holds: refused before the kernel is asked.
        let e = RealtimeArgs {
            cpu: Some(4096),
            ..RealtimeArgs::default()
        }
        .apply()
        .unwrap_err();
        assert!(
            matches!(
                e,
                RealtimeError::Cpu {
                    cpu: 4096,
                    errno: None,
                    ..
                }
            ),
            "{e:?}"
        );
        let text = e.to_string();
        assert!(text.starts_with("--cpu 4096: no such CPU"), "{text}");
        assert!(
            text.contains(&format!("this process may run on CPUs {list}")),
            "{text}"
        );
        // In the set but not on this machine: the kernel's EINVAL.
        let cpu = cpu_set_capacity() - 1;
        assert!(!allowed.contains(&cpu));
        let e = std::thread::spawn(move || {
            RealtimeArgs {
                cpu: Some(cpu),
                ..RealtimeArgs::default()
            }
            .apply()
        })
        .join()
        .unwrap()
        .unwrap_err();
        let text = e.to_string();
        assert!(
            text.starts_with(&format!(
                "--cpu {cpu}: the kernel answered EINVAL (Invalid argument)"
            )),
            "{text}"
        );
        assert!(
            text.contains("does not exist or is not in this process's allowed set"),
            "{text}"
        );
        assert!(
            text.contains(&format!("this process may run on CPUs {list}")),
            "{text}"
        );
        // The refusal changed nothing.
        assert_eq!(allowed_cpus().unwrap(), allowed);
    }

    #[test]
    fn busy_polling_under_fifo_on_one_cpu_is_refused() {
        let all = RealtimeArgs {
            cpu: Some(0),
            rt_priority: Some(10),
            mlockall: false,
        };
        assert!(all.check_busy_poll(false).is_ok());
        let e = all.check_busy_poll(true).unwrap_err();
        assert!(
            e.to_string()
                .starts_with("--busy-poll with --rt-priority 10 and --cpu 0: a thread that spins"),
            "{e}"
        );
        for one in [
            RealtimeArgs {
                cpu: None,
                ..all.clone()
            },
            RealtimeArgs {
                rt_priority: None,
                ..all.clone()
            },
        ] {
            assert!(one.check_busy_poll(true).is_ok(), "{one:?}");
        }
    }

    #[test]
    fn cpu_lists_read_like_the_kernels() {
        assert_eq!(cpu_list(&[]), "none");
        assert_eq!(cpu_list(&[0]), "0");
        assert_eq!(cpu_list(&[0, 1]), "0-1");
        assert_eq!(cpu_list(&[0, 2, 3, 4, 7]), "0,2-4,7");
    }

    #[test]
    fn errnos_say_their_name_and_text() {
        assert_eq!(Errno(libc::EPERM).to_string(), "EPERM (Operation not permitted)");
        assert_eq!(Errno(libc::EINVAL).to_string(), "EINVAL (Invalid argument)");
        assert!(Errno(libc::EDOM).to_string().starts_with("errno "));
    }
}
