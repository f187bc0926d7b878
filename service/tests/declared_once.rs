//! The protocol is declared once, in this crate: the status codes ([`Status::ALL`]),
//! the names ([`names::PREFIX`]), the constants of [`service::wire`], the fields of
//! the wire structs (the controller's signals of `adrc::interface`). docs/PROTOCOL.md
//! and the Python client tests/python/adrc_zenoh_client.py repeat them for people
//! and for other languages; these tests read both files and fail when either has
//! drifted from the declarations. `the_checks_see_drift` makes sure they would.

use std::f64::consts::FRAC_PI_2;

use adrc::interface::{MEASUREMENTS, OUTPUTS};
use service::wire::{names, PROTOCOL_VERSION, SEQ_UNKNOWN, STEP_REPLY_LEN, STEP_REQUEST_LEN};
use service::{ResetReply, Status, StepReply, StepRequest};

const PROTOCOL_MD: &str = include_str!("../../docs/PROTOCOL.md");
const PYTHON_CLIENT: &str = include_str!("../../tests/python/adrc_zenoh_client.py");

/// The type of a wire field.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Ty {
    U64,
    F64,
}

impl Ty {
    /// As PROTOCOL.md writes it.
    fn doc(self) -> &'static str {
        match self {
            Ty::U64 => "u64",
            Ty::F64 => "f64",
        }
    }
    /// The Python `struct` code.
    fn struct_code(self) -> char {
        match self {
            Ty::U64 => 'Q',
            Ty::F64 => 'd',
        }
    }
    /// The Python annotation.
    fn python(self) -> &'static str {
        match self {
            Ty::U64 => "int",
            Ty::F64 => "float",
        }
    }
}

/// The fields of a wire struct in order, as serde sees them: the integers, which
/// serialise as their 8 little-endian bytes (`postcard::fixint::le`), are `u64`, the
/// numbers `f64` (the structs have no other field types).
fn fields_of(value: &impl serde::Serialize) -> Vec<(String, Ty)> {
    let json = serde_json::to_string(value).unwrap();
    let body = json.strip_prefix('{').and_then(|j| j.strip_suffix('}')).unwrap();
    // Split at the commas between fields, not those inside a field's byte array.
    let mut pairs = vec![String::new()];
    let mut depth = 0;
    for c in body.chars() {
        match c {
            '[' => depth += 1,
            ']' => depth -= 1,
            ',' if depth == 0 => {
                pairs.push(String::new());
                continue;
            }
            _ => {}
        }
        pairs.last_mut().unwrap().push(c);
    }
    pairs
        .iter()
        .map(|pair| {
            let (key, value) = pair.split_once(':').unwrap();
            let ty = match serde_json::from_str::<serde_json::Value>(value).unwrap() {
                serde_json::Value::Array(bytes) if bytes.len() == 8 => Ty::U64,
                serde_json::Value::Number(n) if n.is_f64() => Ty::F64,
                other => panic!("field {key}: {other} is neither a fixint u64 nor an f64"),
            };
            (key.trim_matches('"').to_owned(), ty)
        })
        .collect()
}

/// The step request's fields: `seq`, `t`, then the measured angles.
fn request_fields() -> Vec<(String, Ty)> {
    let fields = fields_of(&StepRequest::default());
    let names: Vec<_> = fields.iter().map(|(n, _)| n.as_str()).collect();
    let want: Vec<_> = ["seq", "t"]
        .into_iter()
        .chain(MEASUREMENTS.iter().map(|s| s.name))
        .collect();
    assert_eq!(
        names, want,
        "StepRequest: seq, t, then adrc::interface::MEASUREMENTS"
    );
    fields
}

/// The step reply's fields: `seq`, `status`, then the controller's outputs.
fn reply_fields() -> Vec<(String, Ty)> {
    let fields = fields_of(&StepReply::default());
    let names: Vec<_> = fields.iter().map(|(n, _)| n.as_str()).collect();
    let want: Vec<_> = ["seq", "status"]
        .into_iter()
        .chain(OUTPUTS.iter().map(|s| s.name))
        .collect();
    assert_eq!(
        names, want,
        "StepReply: seq, status, then adrc::interface::OUTPUTS"
    );
    fields
}

/// The Python `struct` format of a struct of `fields`, little-endian.
fn struct_format(fields: &[(String, Ty)]) -> String {
    std::iter::once('<')
        .chain(fields.iter().map(|(_, ty)| ty.struct_code()))
        .collect()
}

/// The size of a little-endian Python `struct` format of `Q` and `d` codes.
fn struct_size(format: &str) -> Option<usize> {
    let codes = format.strip_prefix('<')?;
    codes.chars().map(|c| matches!(c, 'Q' | 'd').then_some(8)).sum()
}

// --- reading the documents ------------------------------------------------------

/// The lines of `text` from the heading that starts with `heading` to the next
/// heading, or the end.
fn section<'a>(text: &'a str, heading: &str) -> Option<Vec<&'a str>> {
    let mut lines = text.lines().skip_while(|l| !l.starts_with(heading));
    let first = lines.next()?;
    Some(
        std::iter::once(first)
            .chain(lines.take_while(|l| !l.starts_with('#')))
            .collect(),
    )
}

/// The cells of a Markdown table row, trimmed and without backticks (`\|` is a `|`
/// inside a cell).
fn cells(row: &str) -> Vec<String> {
    let row = row.trim().trim_start_matches('|').trim_end_matches('|');
    let mut out = vec![String::new()];
    let mut chars = row.chars().peekable();
    while let Some(c) = chars.next() {
        match c {
            '\\' if chars.peek() == Some(&'|') => out.last_mut().unwrap().push(chars.next().unwrap()),
            '|' => out.push(String::new()),
            _ => out.last_mut().unwrap().push(c),
        }
    }
    out.iter().map(|c| c.trim().replace('`', "")).collect()
}

/// The body rows of the first table in `lines` whose header row has these cells.
fn table(lines: &[&str], header: &[&str]) -> Option<Vec<Vec<String>>> {
    let at = lines
        .iter()
        .position(|l| l.starts_with('|') && cells(l) == header)?;
    Some(
        lines[at + 2..]
            .iter()
            .take_while(|l| l.starts_with('|'))
            .map(|l| cells(l))
            .collect(),
    )
}

/// Hex byte pairs of a line of the examples (`01 00 ...`), the words ignored.
fn hex_bytes(line: &str) -> Vec<u8> {
    line.split_whitespace()
        .take_while(|w| !w.starts_with('('))
        .filter(|w| w.len() == 2)
        .filter_map(|w| u8::from_str_radix(w, 16).ok())
        .collect()
}

/// A Python integer literal: decimal or `0x` hexadecimal, `_` allowed.
fn python_int(literal: &str) -> Option<u64> {
    let digits = literal.trim().replace('_', "");
    match digits.strip_prefix("0x").or_else(|| digits.strip_prefix("0X")) {
        Some(hex) => u64::from_str_radix(hex, 16).ok(),
        None => digits.parse().ok(),
    }
}

/// The right-hand side of the module-level assignment `NAME = value`.
fn python_assignment<'a>(source: &'a str, name: &str) -> Option<&'a str> {
    source
        .lines()
        .find_map(|l| l.strip_prefix(name)?.trim_start().strip_prefix('='))
        .map(|v| v.split('#').next().unwrap().trim())
}

/// The format of `NAME = struct.Struct("<fmt>")`.
fn python_struct(source: &str, name: &str) -> Option<String> {
    let v = python_assignment(source, name)?;
    let inner = v.strip_prefix("struct.Struct(")?.strip_suffix(')')?;
    Some(inner.trim_matches(['"', '\'']).to_owned())
}

/// The entries `code: "name",` of the dict `NAME = { ... }`.
fn python_dict(source: &str, name: &str) -> Option<Vec<(u64, String)>> {
    let start = format!("{name} = {{");
    let mut lines = source.lines().skip_while(|l| l.trim() != start);
    lines.next()?;
    lines
        .take_while(|l| l.trim() != "}")
        .map(|l| {
            let (code, value) = l.trim().trim_end_matches(',').split_once(':')?;
            Some((
                python_int(code)?,
                value.trim().trim_matches(['"', '\'']).to_owned(),
            ))
        })
        .collect()
}

/// The annotated fields `name: type` of `class NAME(...):`.
fn python_class_fields(source: &str, name: &str) -> Option<Vec<(String, String)>> {
    let start = format!("class {name}(");
    let mut lines = source.lines().skip_while(|l| !l.starts_with(&start));
    lines.next()?;
    Some(
        lines
            .take_while(|l| l.starts_with("    "))
            .filter_map(|l| {
                let (field, ty) = l.trim().split_once(':')?;
                Some((field.trim().to_owned(), ty.trim().to_owned()))
            })
            .collect(),
    )
}

// --- the checks ----------------------------------------------------------------------

/// Collects what disagrees.
#[derive(Default)]
struct Drifts(Vec<String>);

impl Drifts {
    fn check<T: PartialEq + std::fmt::Debug>(&mut self, what: &str, found: T, declared: T) {
        if found != declared {
            self.0
                .push(format!("{what}: found {found:?}, declared {declared:?}"));
        }
    }
    fn require(&mut self, what: &str, ok: bool) {
        if !ok {
            self.0.push(what.to_owned());
        }
    }
}

/// The byte table `rows` against `fields`: offsets 0, 8, 16, ..., 8 bytes each.
fn check_byte_table(d: &mut Drifts, what: &str, rows: &[Vec<String>], fields: &[(String, Ty)]) {
    let found: Vec<_> = rows
        .iter()
        .map(|r| r.iter().take(4).cloned().collect::<Vec<_>>())
        .collect();
    let declared: Vec<_> = fields
        .iter()
        .enumerate()
        .map(|(i, (name, ty))| vec![(8 * i).to_string(), "8".into(), ty.doc().into(), name.clone()])
        .collect();
    d.check(&format!("{what}: offset, size, type, field"), found, declared);
}

/// The words of `text` joined by single spaces (prose reflowed any way reads the same).
fn words(text: &str) -> String {
    text.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// Where docs/PROTOCOL.md disagrees with the declarations.
fn protocol_drifts(doc: &str) -> Vec<String> {
    let mut d = Drifts::default();
    let prose = words(doc);
    let statuses = section(doc, "## 3. Status codes")
        .and_then(|l| table(&l, &["code", "name", "when", "state change"]))
        .unwrap_or_default();
    names_drifts(&mut d, doc);
    layout_drifts(&mut d, doc);
    example_drifts(&mut d, doc, &prose);
    status_drifts(&mut d, &statuses, &prose);
    limit_drifts(&mut d, &statuses, &prose);
    #[cfg(feature = "server")]
    tolerance_drifts(&mut d, doc, &statuses);
    d.0
}

/// §1: the names of an instance's endpoints.
fn names_drifts(d: &mut Drifts, doc: &str) {
    let names_rows = section(doc, "## 1. Instances and names")
        .and_then(|l| table(&l, &["name", "zenoh", "iceoryx2"]))
        .unwrap_or_default();
    let step = names::step("<instance>");
    d.check(
        "§1: the names",
        names_rows.iter().map(|r| r[0].clone()).collect::<Vec<_>>(),
        vec![
            step.clone(),
            names::reset("<instance>"),
            names::alive("<instance>"),
            format!("{}, .../reset/reply", service::iox::reply_event(&step)),
        ],
    );
}

/// §2.1, §2.2, §2.4: the byte layouts and their Python formats.
fn layout_drifts(d: &mut Drifts, doc: &str) {
    for (heading, len, fields) in [
        ("### 2.1 Step request", STEP_REQUEST_LEN, request_fields()),
        ("### 2.2 Step reply", STEP_REPLY_LEN, reply_fields()),
    ] {
        let Some(lines) = section(doc, heading) else {
            d.require(&format!("a section {heading}"), false);
            continue;
        };
        let format = struct_format(&fields);
        d.require(
            &format!("{heading}: heading says {len} bytes and `{format}`"),
            lines[0].contains(&format!("— {len} bytes")) && lines[0].contains(&format!("`{format}`")),
        );
        match table(&lines, &["offset", "size", "type", "field", "meaning"]) {
            Some(rows) => check_byte_table(d, heading, &rows, &fields),
            None => d.require(&format!("{heading}: a table of offset, size, type, field"), false),
        }
    }
    let reply_rows = section(doc, "### 2.2 Step reply")
        .and_then(|l| table(&l, &["offset", "size", "type", "field", "meaning"]))
        .unwrap_or_default();
    let seq_unknown = format!("0x{SEQ_UNKNOWN:X}");
    d.require(
        &format!("§2.2: the seq row names SEQ_UNKNOWN as {seq_unknown}"),
        reply_rows
            .first()
            .is_some_and(|r| r.iter().any(|c| c.contains(&seq_unknown))),
    );
    let reset_rows = section(doc, "### 2.4 Reset reply")
        .and_then(|l| table(&l, &["offset", "size", "type", "field"]))
        .unwrap_or_default();
    let head_len = ResetReply::new(Status::Ok, "").encode().len();
    d.check(
        "§2.4: the status head",
        reset_rows.first().map(|r| r[..3].to_vec()),
        Some(vec!["0".into(), head_len.to_string(), "u64".into()]),
    );
}

/// §2.2's examples, byte for byte.
fn example_drifts(d: &mut Drifts, doc: &str, prose: &str) {
    let example = |label: &str| {
        doc.lines()
            .find(|l| l.starts_with(label))
            .map(|l| hex_bytes(&l[label.len()..]))
            .unwrap_or_default()
    };
    let request = StepRequest {
        seq: 1,
        t: 0.001,
        theta1: FRAC_PI_2,
        theta2: 0.0,
    };
    d.check(
        "§2.2 example request",
        example("request"),
        request.encode().to_vec(),
    );
    let reply = StepReply::ok(1, &adrc::Sample::default()).encode();
    d.check(
        "§2.2 example reply (seq, status)",
        example("reply"),
        reply[..16].to_vec(),
    );
    let bad = StepReply::error(SEQ_UNKNOWN, Status::BadLength).encode();
    let bad_head: String = bad[..16].iter().map(|b| format!("{b:02x} ")).collect();
    d.require(
        &format!(
            "§2.2: a 31-byte request's reply is `{}` then {} zero bytes",
            bad_head.trim(),
            STEP_REPLY_LEN - 16
        ),
        prose.contains(&format!(
            "`{}` followed by {} zero bytes",
            bad_head.trim(),
            STEP_REPLY_LEN - 16
        )) && bad[16..].iter().all(|&b| b == 0),
    );
}

/// §3: the status codes.
fn status_drifts(d: &mut Drifts, statuses: &[Vec<String>], prose: &str) {
    let found: Vec<_> = statuses.iter().map(|r| (r[0].clone(), r[1].clone())).collect();
    let declared: Vec<_> = Status::ALL
        .iter()
        .map(|s| (s.code().to_string(), s.name().to_owned()))
        .collect();
    d.check("§3: code, name", found, declared);
    d.require(
        "§3: the first reserved code",
        prose.contains(&format!("Codes {} and above are reserved", Status::ALL.len())),
    );
}

/// §2.3, §2.4, §3: the limits of the inputs: the largest angle (four turns) that
/// `non_finite_input` refuses beyond, the longest reset payload and reset message.
fn limit_drifts(d: &mut Drifts, statuses: &[Vec<String>], prose: &str) {
    let turns = adrc::interface::MAX_ABS_ANGLE / std::f64::consts::TAU;
    let beyond = format!("beyond ±{turns} turns ({}π rad)", 2.0 * turns);
    d.require(
        &format!("§3: non_finite_input names the angles {beyond}"),
        statuses
            .iter()
            .any(|r| r[1] == Status::NonFiniteInput.name() && r[2].ends_with(&beyond)),
    );
    d.require(
        &format!("§3: the largest angle is |θ| > {}π rad", 2.0 * turns),
        prose.contains(&format!("|θ| > {}π rad", 2.0 * turns)),
    );
    d.require(
        &format!(
            "§2.3: a reset payload of at most {} bytes",
            service::wire::MAX_RESET_LEN
        ),
        prose.contains(&format!("of at most {} bytes", service::wire::MAX_RESET_LEN)),
    );
    d.require(
        &format!(
            "§2.4: a reset message of at most {} bytes",
            service::wire::MAX_RESET_MESSAGE_LEN
        ),
        prose.contains(&format!(
            "(at most {} bytes)",
            service::wire::MAX_RESET_MESSAGE_LEN
        )),
    );
}

/// §2.1, §3, §4: the time tolerance of a step's `t`.
#[cfg(feature = "server")]
fn tolerance_drifts(d: &mut Drifts, doc: &str, statuses: &[Vec<String>]) {
    let tolerance = format!("{:e} s", service::session::STEP_TIME_TOLERANCE_S);
    d.require(
        &format!("§2.1: t must match within {tolerance}"),
        doc.contains(&format!("must match within {tolerance}")),
    );
    d.require(
        &format!("§3: bad_time beyond {tolerance}"),
        statuses
            .iter()
            .any(|r| r[1] == "bad_time" && r[2].ends_with(&format!("> {tolerance}"))),
    );
    d.require(
        &format!("§4: within {tolerance}"),
        section(doc, "## 4. Session rules")
            .is_some_and(|l| words(&l.join(" ")).contains(&format!("within {tolerance}"))),
    );
}

/// Where the Python client disagrees with the declarations.
fn python_drifts(py: &str) -> Vec<String> {
    let mut d = Drifts::default();
    d.check(
        "PROTOCOL_VERSION",
        python_assignment(py, "PROTOCOL_VERSION").and_then(python_int),
        Some(PROTOCOL_VERSION),
    );
    d.check(
        "PREFIX",
        python_assignment(py, "PREFIX").map(|v| v.trim_matches(['"', '\''])),
        Some(names::PREFIX),
    );
    d.check(
        "SEQ_UNKNOWN",
        python_assignment(py, "SEQ_UNKNOWN").and_then(python_int),
        Some(SEQ_UNKNOWN),
    );
    for (name, len, fields) in [
        ("STEP_REQUEST", STEP_REQUEST_LEN, request_fields()),
        ("STEP_REPLY", STEP_REPLY_LEN, reply_fields()),
    ] {
        let format = python_struct(py, name);
        d.check(name, format.clone(), Some(struct_format(&fields)));
        d.check(
            &format!("{name} size"),
            format.as_deref().and_then(struct_size),
            Some(len),
        );
    }
    d.check(
        "RESET_REPLY_HEAD",
        python_struct(py, "RESET_REPLY_HEAD")
            .as_deref()
            .and_then(struct_size),
        Some(ResetReply::new(Status::Ok, "").encode().len()),
    );
    d.check(
        "STATUS",
        python_dict(py, "STATUS"),
        Some(
            Status::ALL
                .iter()
                .map(|s| (s.code(), s.name().to_owned()))
                .collect(),
        ),
    );
    d.check(
        "class StepReply",
        python_class_fields(py, "StepReply"),
        Some(
            reply_fields()
                .into_iter()
                .map(|(name, ty)| (name, ty.python().to_owned()))
                .collect(),
        ),
    );
    for (end, declared) in [
        ("step", names::step("{instance}")),
        ("reset", names::reset("{instance}")),
        ("alive", names::alive("{instance}")),
    ] {
        let key = format!("f\"{{PREFIX}}/{{instance}}/{end}\"");
        d.require(&format!("the key expression {key}"), py.contains(&key));
        d.check(
            &format!("{key} with PREFIX"),
            key.trim_start_matches("f\"")
                .trim_end_matches('"')
                .replace("{PREFIX}", names::PREFIX),
            declared,
        );
    }
    d.0
}

#[test]
fn protocol_md_agrees_with_the_code() {
    let drifts = protocol_drifts(PROTOCOL_MD);
    assert!(
        drifts.is_empty(),
        "docs/PROTOCOL.md has drifted:\n{}",
        drifts.join("\n")
    );
}

#[test]
fn the_python_client_agrees_with_the_code() {
    let drifts = python_drifts(PYTHON_CLIENT);
    assert!(
        drifts.is_empty(),
        "tests/python/adrc_zenoh_client.py has drifted:\n{}",
        drifts.join("\n")
    );
}

#[test]
fn the_prefix_names_the_protocol_version() {
    assert!(
        names::PREFIX.ends_with(&format!("/v{PROTOCOL_VERSION}")),
        "{}",
        names::PREFIX
    );
}

/// Each edit is one drift of the kind the checks are for; each must be seen.
#[test]
fn the_checks_see_drift() {
    let doc_edits = [
        ("| 5 | `bad_time` |", "| 5 | `late_time` |"),
        ("| 9 | `invalid_parameters` |", "| 10 | `invalid_parameters` |"),
        ("Codes 13 and above", "Codes 14 and above"),
        (
            "| 24 | 8 | f64 | `flat_output` |",
            "| 24 | 8 | f64 | `flat_reference` |",
        ),
        ("| 16 | 8 | f64 | `theta1` |", "| 16 | 8 | f64 | `theta_1` |"),
        ("— 56 bytes", "— 64 bytes"),
        ("`<QQddddd`", "`<QQdddd`"),
        ("`0xFFFFFFFFFFFFFFFF`", "`0xFFFFFFFF`"),
        (
            "| `pendubot/adrc/v1/<instance>/alive` |",
            "| `pendubot/adrc/v2/<instance>/alive` |",
        ),
        (
            "| `pendubot/adrc/v1/<instance>/step/reply`",
            "| `pendubot/adrc/v1/<instance>/step/done`",
        ),
        ("fc a9 f1 d2 4d 62 50 3f", "fc a9 f1 d2 4d 62 50 3e"),
        ("by 40 zero bytes", "by 48 zero bytes"),
        ("| 0 | 8 | u64 | `status` (§3)", "| 0 | 4 | u32 | `status` (§3)"),
        ("is beyond ±4 turns (8π rad) |", "is beyond ±2 turns (4π rad) |"),
        ("when |θ| > 8π rad", "when |θ| > 4π rad"),
        ("of at most 65536 bytes", "of at most 4096 bytes"),
        ("(at most 1024 bytes)", "(at most 512 bytes)"),
        #[cfg(feature = "server")]
        ("must match within 1e-9 s", "must match within 1e-6 s"),
    ];
    for (from, to) in doc_edits {
        assert!(
            PROTOCOL_MD.contains(from),
            "PROTOCOL.md no longer has {from:?}: update this test"
        );
        let drifts = protocol_drifts(&PROTOCOL_MD.replacen(from, to, 1));
        assert!(!drifts.is_empty(), "PROTOCOL.md: {from:?} -> {to:?} is not seen");
    }
    let python_edits = [
        ("PROTOCOL_VERSION = 1", "PROTOCOL_VERSION = 2"),
        ("PREFIX = \"pendubot/adrc/v1\"", "PREFIX = \"pendubot/adrc\""),
        ("SEQ_UNKNOWN = 0xFFFF_FFFF_FFFF_FFFF", "SEQ_UNKNOWN = 0xFFFF_FFFF"),
        ("struct.Struct(\"<Qddd\")", "struct.Struct(\"<Qdd\")"),
        ("struct.Struct(\"<QQddddd\")", "struct.Struct(\"<QQdddd\")"),
        ("    5: \"bad_time\",", "    5: \"late\","),
        ("    9: \"invalid_parameters\",\n", ""),
        ("    tracking_error: float", "    tracking_err: float"),
        ("    status: int", "    status: float"),
        (
            "f\"{PREFIX}/{instance}/reset\"",
            "f\"{PREFIX}/{instance}/restart\"",
        ),
    ];
    for (from, to) in python_edits {
        assert!(
            PYTHON_CLIENT.contains(from),
            "the Python client no longer has {from:?}: update this test"
        );
        let drifts = python_drifts(&PYTHON_CLIENT.replacen(from, to, 1));
        assert!(
            !drifts.is_empty(),
            "Python client: {from:?} -> {to:?} is not seen"
        );
    }
}
