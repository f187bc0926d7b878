//! Messages the FMU sends to the master's logger, kept per instance.

use std::ffi::{c_char, c_void, CStr};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

use crate::fmi2;

/// One logged message.
#[derive(Debug, Clone, PartialEq)]
pub struct LogMessage {
    /// The status the FMU logged with.
    pub status: fmi2::fmi2Status,
    /// The category.
    pub category: String,
    /// The text.
    pub message: String,
}

/// Where one instance's messages go (its address is the component environment).
#[derive(Debug, Default)]
pub(crate) struct Sink {
    pub(crate) messages: Mutex<Vec<LogMessage>>,
    /// How many messages have arrived (a cheap way to tell whether a call logged).
    pub(crate) count: AtomicUsize,
    pub(crate) echo: bool,
}

unsafe extern "C" {
    /// In logger.c: formats the variadic message, then calls [`fmi_host_log`].
    pub(crate) fn fmi_host_logger(
        env: fmi2::fmi2ComponentEnvironment,
        instance: fmi2::fmi2String,
        status: fmi2::fmi2Status,
        category: fmi2::fmi2String,
        format: fmi2::fmi2String,
        ...
    );
}

fn text(s: *const c_char) -> String {
    if s.is_null() {
        String::new()
    } else {
        // SAFETY: the FMU passes NUL-terminated strings.
        unsafe { CStr::from_ptr(s) }.to_string_lossy().into_owned()
    }
}

/// Called by logger.c with the formatted message.
#[no_mangle]
extern "C" fn fmi_host_log(
    env: *mut c_void,
    instance: *const c_char,
    status: fmi2::fmi2Status,
    category: *const c_char,
    message: *const c_char,
) {
    if env.is_null() {
        return;
    }
    // SAFETY: the environment is the address of the instance's boxed Sink, alive
    // as long as the instance.
    let sink = unsafe { &*(env as *const Sink) };
    let entry = LogMessage {
        status,
        category: text(category),
        message: text(message),
    };
    if sink.echo {
        eprintln!("[{}] {}: {}", text(instance), entry.category, entry.message);
    }
    if let Ok(mut messages) = sink.messages.lock() {
        messages.push(entry);
    }
    sink.count.fetch_add(1, Ordering::Relaxed);
}
