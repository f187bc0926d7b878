//! modelDescription.xml: written from a [`ModelDescription`], and read back.

use std::io::Cursor;

use quick_xml::events::{BytesDecl, BytesEnd, BytesStart, Event};
use quick_xml::{Reader, Writer};

use crate::model::{format_real, Causality, Initial, ModelDescription, VarType};

/// The tool named in `generationTool`.
pub const GENERATION_TOOL: &str = concat!("pendubot-adrc modeldesc ", env!("CARGO_PKG_VERSION"));

/// A modelDescription.xml that cannot be read.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    /// Not well-formed XML.
    #[error("modelDescription.xml is not well-formed: {0}")]
    Xml(#[from] quick_xml::Error),
    /// An attribute could not be read.
    #[error("modelDescription.xml: bad attribute: {0}")]
    Attribute(String),
    /// A required element or attribute is missing.
    #[error("modelDescription.xml: {0}")]
    Missing(&'static str),
    /// A model description of another FMI version.
    #[error("modelDescription.xml: fmiVersion is {0}; only FMI 2.0 is supported")]
    Version(String),
}

type W = Writer<Cursor<Vec<u8>>>;

fn start(w: &mut W, name: &str, attrs: &[(&str, String)]) {
    let mut e = BytesStart::new(name);
    for (k, v) in attrs {
        e.push_attribute((*k, v.as_str()));
    }
    w.write_event(Event::Start(e)).expect("writing to memory");
}

fn empty(w: &mut W, name: &str, attrs: &[(&str, String)]) {
    let mut e = BytesStart::new(name);
    for (k, v) in attrs {
        e.push_attribute((*k, v.as_str()));
    }
    w.write_event(Event::Empty(e)).expect("writing to memory");
}

fn end(w: &mut W, name: &str) {
    w.write_event(Event::End(BytesEnd::new(name)))
        .expect("writing to memory");
}

/// modelDescription.xml (FMI 2.0, Co-Simulation) for `md`. The ModelStructure is
/// derived from the table: every output is listed under `<Outputs>` with the
/// indices of the inputs it depends on, and under `<InitialUnknowns>` (all outputs
/// are `initial="calculated"`; no dependencies attribute, i.e. on all knowns).
pub fn write(md: &ModelDescription) -> String {
    let mut w = Writer::new_with_indent(Cursor::new(Vec::new()), b' ', 2);
    w.write_event(Event::Decl(BytesDecl::new("1.0", Some("UTF-8"), None)))
        .expect("writing to memory");
    start(
        &mut w,
        "fmiModelDescription",
        &[
            ("fmiVersion", "2.0".into()),
            ("modelName", md.model_name.into()),
            ("guid", md.guid()),
            ("description", md.description.into()),
            ("generationTool", GENERATION_TOOL.into()),
            ("variableNamingConvention", "flat".into()),
            ("numberOfEventIndicators", "0".into()),
        ],
    );
    let caps = md.capabilities;
    empty(
        &mut w,
        "CoSimulation",
        &[
            ("modelIdentifier", md.model_identifier.into()),
            ("needsExecutionTool", "false".into()),
            (
                "canHandleVariableCommunicationStepSize",
                caps.can_handle_variable_communication_step_size.to_string(),
            ),
            ("canInterpolateInputs", "false".into()),
            ("maxOutputDerivativeOrder", "0".into()),
            ("canRunAsynchronuously", "false".into()),
            ("canBeInstantiatedOnlyOncePerProcess", "false".into()),
            ("canNotUseMemoryManagementFunctions", "true".into()),
            ("canGetAndSetFMUstate", caps.can_get_and_set_fmu_state.to_string()),
            ("canSerializeFMUstate", caps.can_serialize_fmu_state.to_string()),
            ("providesDirectionalDerivative", "false".into()),
        ],
    );
    if !md.units.is_empty() {
        start(&mut w, "UnitDefinitions", &[]);
        for u in &md.units {
            start(&mut w, "Unit", &[("name", u.name.into())]);
            let attrs: Vec<(&str, String)> = crate::Unit::BASE_NAMES
                .iter()
                .zip(u.base)
                .filter(|(_, e)| *e != 0)
                .map(|(n, e)| (*n, e.to_string()))
                .collect();
            empty(&mut w, "BaseUnit", &attrs);
            end(&mut w, "Unit");
        }
        end(&mut w, "UnitDefinitions");
    }
    if !md.log_categories.is_empty() {
        start(&mut w, "LogCategories", &[]);
        for c in &md.log_categories {
            empty(
                &mut w,
                "Category",
                &[("name", c.name.into()), ("description", c.description.into())],
            );
        }
        end(&mut w, "LogCategories");
    }
    let de = md.default_experiment;
    empty(
        &mut w,
        "DefaultExperiment",
        &[
            ("startTime", format_real(de.start_time)),
            ("stopTime", format_real(de.stop_time)),
            ("stepSize", format_real(de.step_size)),
        ],
    );
    start(&mut w, "ModelVariables", &[]);
    for (i, v) in md.variables.iter().enumerate() {
        w.write_event(Event::Comment(quick_xml::events::BytesText::new(&format!(
            " index {} ",
            i + 1
        ))))
        .expect("writing to memory");
        let mut attrs = vec![
            ("name", v.name.to_string()),
            ("valueReference", v.value_reference.to_string()),
            ("causality", v.causality.as_str().to_string()),
            ("variability", v.variability.as_str().to_string()),
        ];
        if let Some(initial) = v.initial {
            attrs.push(("initial", initial.as_str().to_string()));
        }
        if !v.description.is_empty() {
            attrs.push(("description", v.description.clone()));
        }
        start(&mut w, "ScalarVariable", &attrs);
        let mut type_attrs = Vec::new();
        if let Some(s) = v.start.attribute() {
            type_attrs.push(("start", s));
        }
        if let Some(unit) = v.unit {
            type_attrs.push(("unit", unit.to_string()));
        }
        if let Some(b) = &v.bounds {
            let number = |x: f64| match v.var_type() {
                VarType::Integer => format!("{}", x as i64),
                _ => format_real(x),
            };
            type_attrs.push(("min", number(b.min)));
            type_attrs.push(("max", number(b.max)));
        }
        empty(&mut w, v.var_type().element(), &type_attrs);
        end(&mut w, "ScalarVariable");
    }
    end(&mut w, "ModelVariables");

    start(&mut w, "ModelStructure", &[]);
    let outputs: Vec<(usize, &crate::Variable)> = md
        .variables
        .iter()
        .enumerate()
        .filter(|(_, v)| v.causality == Causality::Output)
        .map(|(i, v)| (i + 1, v))
        .collect();
    if !outputs.is_empty() {
        start(&mut w, "Outputs", &[]);
        for (index, v) in &outputs {
            let deps: Vec<String> = v
                .depends_on
                .iter()
                .map(|d| md.index_of(d).expect("checked dependency").to_string())
                .collect();
            empty(
                &mut w,
                "Unknown",
                &[("index", index.to_string()), ("dependencies", deps.join(" "))],
            );
        }
        end(&mut w, "Outputs");
    }
    let initial_unknowns: Vec<usize> = md
        .variables
        .iter()
        .enumerate()
        .filter(|(_, v)| {
            let calculated = matches!(v.initial, Some(Initial::Calculated) | Some(Initial::Approx));
            (v.causality == Causality::Output && calculated) || v.causality == Causality::CalculatedParameter
        })
        .map(|(i, _)| i + 1)
        .collect();
    if !initial_unknowns.is_empty() {
        start(&mut w, "InitialUnknowns", &[]);
        for index in initial_unknowns {
            empty(&mut w, "Unknown", &[("index", index.to_string())]);
        }
        end(&mut w, "InitialUnknowns");
    }
    end(&mut w, "ModelStructure");
    end(&mut w, "fmiModelDescription");
    let mut s = String::from_utf8(w.into_inner().into_inner()).expect("UTF-8");
    s.push('\n');
    s
}

/// A variable as read back from modelDescription.xml.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ReadVariable {
    /// name.
    pub name: String,
    /// valueReference.
    pub value_reference: u32,
    /// causality (default "local").
    pub causality: String,
    /// variability (default "continuous").
    pub variability: String,
    /// initial, if given.
    pub initial: Option<String>,
    /// Type element: Real, Integer, Boolean, String.
    pub var_type: String,
    /// start, if given.
    pub start: Option<String>,
    /// unit, if given.
    pub unit: Option<String>,
    /// min, if given.
    pub min: Option<String>,
    /// max, if given.
    pub max: Option<String>,
}

/// An `<Unknown>` of the ModelStructure.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ReadUnknown {
    /// 1-based index into the variables.
    pub index: usize,
    /// The dependencies, `None` when the attribute is absent (depends on all).
    pub dependencies: Option<Vec<usize>>,
}

/// What [`read`] gets out of a modelDescription.xml.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ReadDescription {
    /// fmiVersion.
    pub fmi_version: String,
    /// modelName.
    pub model_name: String,
    /// guid.
    pub guid: String,
    /// CoSimulation's modelIdentifier.
    pub model_identifier: String,
    /// Unit names.
    pub units: Vec<String>,
    /// Log category names.
    pub log_categories: Vec<String>,
    /// DefaultExperiment (start, stop, step).
    pub default_experiment: Option<(f64, f64, f64)>,
    /// The variables, in order.
    pub variables: Vec<ReadVariable>,
    /// ModelStructure/Outputs.
    pub outputs: Vec<ReadUnknown>,
    /// ModelStructure/InitialUnknowns.
    pub initial_unknowns: Vec<ReadUnknown>,
}

fn attributes(e: &BytesStart<'_>) -> Result<Vec<(String, String)>, ReadError> {
    e.attributes()
        .map(|a| {
            let a = a.map_err(|err| ReadError::Attribute(err.to_string()))?;
            let key = String::from_utf8_lossy(a.key.as_ref()).into_owned();
            let value = a
                .unescape_value()
                .map_err(|err| ReadError::Attribute(err.to_string()))?
                .into_owned();
            Ok((key, value))
        })
        .collect()
}

fn get(attrs: &[(String, String)], key: &str) -> Option<String> {
    attrs.iter().find(|(k, _)| k == key).map(|(_, v)| v.clone())
}

fn number<T: std::str::FromStr>(attrs: &[(String, String)], key: &'static str) -> Result<T, ReadError> {
    get(attrs, key)
        .ok_or(ReadError::Missing(key))?
        .parse()
        .map_err(|_| ReadError::Attribute(format!("{key} is not a number")))
}

/// Reads a modelDescription.xml (the parts this project uses).
pub fn read(xml: &str) -> Result<ReadDescription, ReadError> {
    let mut reader = Reader::from_str(xml);
    let mut out = ReadDescription::default();
    let mut section = String::new();
    loop {
        let event = reader.read_event()?;
        let (e, is_start) = match &event {
            Event::Start(e) => (e, true),
            Event::Empty(e) => (e, false),
            Event::End(e) => {
                let name = String::from_utf8_lossy(e.name().as_ref()).into_owned();
                if name == section {
                    section.clear();
                }
                continue;
            }
            Event::Eof => break,
            _ => continue,
        };
        let name = String::from_utf8_lossy(e.name().as_ref()).into_owned();
        let attrs = attributes(e)?;
        match name.as_str() {
            "fmiModelDescription" => {
                out.fmi_version = get(&attrs, "fmiVersion").ok_or(ReadError::Missing("fmiVersion"))?;
                if out.fmi_version != "2.0" {
                    return Err(ReadError::Version(out.fmi_version));
                }
                out.model_name = get(&attrs, "modelName").ok_or(ReadError::Missing("modelName"))?;
                out.guid = get(&attrs, "guid").ok_or(ReadError::Missing("guid"))?;
            }
            "CoSimulation" => {
                out.model_identifier =
                    get(&attrs, "modelIdentifier").ok_or(ReadError::Missing("modelIdentifier"))?;
            }
            "Unit" => out.units.extend(get(&attrs, "name")),
            "Category" => out.log_categories.extend(get(&attrs, "name")),
            "DefaultExperiment" => {
                out.default_experiment = Some((
                    number(&attrs, "startTime")?,
                    number(&attrs, "stopTime")?,
                    number(&attrs, "stepSize")?,
                ))
            }
            "ScalarVariable" => out.variables.push(ReadVariable {
                name: get(&attrs, "name").ok_or(ReadError::Missing("name"))?,
                value_reference: number(&attrs, "valueReference")?,
                causality: get(&attrs, "causality").unwrap_or_else(|| "local".into()),
                variability: get(&attrs, "variability").unwrap_or_else(|| "continuous".into()),
                initial: get(&attrs, "initial"),
                ..ReadVariable::default()
            }),
            "Real" | "Integer" | "Boolean" | "String" | "Enumeration" if section.is_empty() => {
                if let Some(v) = out.variables.last_mut() {
                    v.var_type = name.clone();
                    v.start = get(&attrs, "start");
                    v.unit = get(&attrs, "unit");
                    v.min = get(&attrs, "min");
                    v.max = get(&attrs, "max");
                }
            }
            "Outputs" | "Derivatives" | "InitialUnknowns" if is_start => section = name.clone(),
            "Unknown" => {
                let unknown = ReadUnknown {
                    index: number(&attrs, "index")?,
                    dependencies: get(&attrs, "dependencies")
                        .map(|d| d.split_whitespace().map(|i| i.parse().unwrap_or(0)).collect()),
                };
                match section.as_str() {
                    "Outputs" => out.outputs.push(unknown),
                    "InitialUnknowns" => out.initial_unknowns.push(unknown),
                    _ => {}
                }
            }
            _ => {}
        }
    }
    if out.guid.is_empty() {
        return Err(ReadError::Missing("fmiModelDescription"));
    }
    Ok(out)
}
