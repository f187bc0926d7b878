//! Messages to the master's logger: always with the fixed format `"%s"`, under
//! one of the declared log categories, only when that category is on.

use std::ffi::{c_char, CStr, CString};

use modeldesc::LogCategory;

use crate::fmi2;

/// The log categories every FMU of the project declares.
pub const LOG_CATEGORIES: [LogCategory; 3] = [
    LogCategory {
        name: "logStatusError",
        description: "Errors: illegal call sequences, refused values, steps and states (on by default)",
    },
    LogCategory {
        name: "logStatusWarning",
        description: "Warnings (follows loggingOn)",
    },
    LogCategory {
        name: "logCalls",
        description: "Every fmi2 function call (follows loggingOn)",
    },
];

/// Index of `logStatusError` in [`LOG_CATEGORIES`].
pub const ERROR: usize = 0;
/// Index of `logStatusWarning`.
pub const WARNING: usize = 1;
/// Index of `logCalls`.
pub const CALLS: usize = 2;

/// The master's logger for one instance.
#[derive(Debug)]
pub struct Logger {
    callback: unsafe extern "C" fn(
        fmi2::fmi2ComponentEnvironment,
        fmi2::fmi2String,
        fmi2::fmi2Status,
        fmi2::fmi2String,
        fmi2::fmi2String,
        ...
    ),
    environment: fmi2::fmi2ComponentEnvironment,
    instance_name: CString,
    categories: Vec<CString>,
    enabled: Vec<bool>,
}

// The environment pointer belongs to the master, which calls each instance from
// one thread at a time (FMI 2.0); the logger travels with its instance.
unsafe impl Send for Logger {}

const FORMAT: &CStr = c"%s";

impl Logger {
    /// A logger; `logStatusError` is on, the other categories follow `logging_on`.
    pub fn new(
        callback: unsafe extern "C" fn(
            fmi2::fmi2ComponentEnvironment,
            fmi2::fmi2String,
            fmi2::fmi2Status,
            fmi2::fmi2String,
            fmi2::fmi2String,
            ...
        ),
        environment: fmi2::fmi2ComponentEnvironment,
        instance_name: CString,
        logging_on: bool,
    ) -> Self {
        Self {
            callback,
            environment,
            instance_name,
            categories: LOG_CATEGORIES
                .iter()
                .map(|c| CString::new(c.name).expect("no NUL"))
                .collect(),
            enabled: LOG_CATEGORIES
                .iter()
                .enumerate()
                .map(|(i, _)| i == ERROR || logging_on)
                .collect(),
        }
    }

    /// The instance name.
    pub fn instance_name(&self) -> &str {
        self.instance_name.to_str().unwrap_or("?")
    }

    /// Whether `category` is on.
    #[inline]
    pub fn enabled(&self, category: usize) -> bool {
        self.enabled[category]
    }

    /// fmi2SetDebugLogging: `names` empty sets every category; otherwise each name
    /// must be declared, or nothing changes and the unknown name is returned.
    pub fn set(&mut self, on: bool, names: &[&str]) -> Result<(), UnknownCategory> {
        if names.is_empty() {
            self.enabled.iter_mut().for_each(|e| *e = on);
            return Ok(());
        }
        let mut indices = Vec::new();
        for name in names {
            match LOG_CATEGORIES.iter().position(|c| c.name == *name) {
                Some(i) => indices.push(i),
                None => return Err(UnknownCategory((*name).to_owned())),
            }
        }
        for i in indices {
            self.enabled[i] = on;
        }
        Ok(())
    }

    /// Sends `message` under `category` with `status`, if the category is on.
    pub fn log(&self, status: fmi2::fmi2Status, category: usize, message: &str) {
        if !self.enabled[category] {
            return;
        }
        let text = CString::new(message.replace('\0', " ")).expect("NULs replaced");
        // SAFETY: the callback is the master's logger given to fmi2Instantiate; the
        // format is "%s" and the one argument is a NUL-terminated string.
        unsafe {
            (self.callback)(
                self.environment,
                self.instance_name.as_ptr(),
                status,
                self.categories[category].as_ptr(),
                FORMAT.as_ptr(),
                text.as_ptr() as *const c_char,
            );
        }
    }
}

/// A log category that the model description does not declare (its name).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct UnknownCategory(pub String);
