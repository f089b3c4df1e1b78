//! A small reader for SPICE text kernels (frame kernels): the `\begindata` assignments, and the
//! fixed rotation of a TK frame relative to its base.

use nalgebra::Matrix3;
use std::collections::BTreeMap;

#[derive(Debug, thiserror::Error, PartialEq)]
#[non_exhaustive]
pub enum TextKernelError {
    #[error("text kernel: {0}")]
    Malformed(String),
    #[error("text kernel has no variable {0}")]
    Missing(String),
}

#[derive(Clone, Debug, PartialEq)]
pub enum KernelValue {
    Number(f64),
    Text(String),
}

/// Variables of a text kernel, in name order.
#[derive(Clone, Debug, Default)]
pub struct TextKernel {
    pub variables: BTreeMap<String, Vec<KernelValue>>,
}

impl TextKernel {
    pub fn parse(text: &str) -> Result<Self, TextKernelError> {
        let mut data = String::new();
        let mut in_data = false;
        for line in text.lines() {
            let t = line.trim();
            if t == "\\begindata" {
                in_data = true;
            } else if t == "\\begintext" {
                in_data = false;
            } else if in_data {
                data.push_str(line);
                data.push('\n');
            }
        }
        let mut kernel = TextKernel::default();
        let mut rest = data.as_str();
        while let Some(eq) = rest.find('=') {
            let name = rest[..eq].trim().trim_end_matches('+').trim().to_string();
            if name.is_empty() || name.contains(char::is_whitespace) {
                return Err(TextKernelError::Malformed(format!("bad variable name {name:?}")));
            }
            let after = rest[eq + 1..].trim_start();
            let (values_text, remainder) = if let Some(stripped) = after.strip_prefix('(') {
                let close =
                    stripped.find(')').ok_or_else(|| TextKernelError::Malformed(format!("{name}: no closing ')'")))?;
                (&stripped[..close], &stripped[close + 1..])
            } else {
                let end = after.find('\n').unwrap_or(after.len());
                (&after[..end], &after[end..])
            };
            kernel.variables.entry(name).or_default().extend(parse_values(values_text)?);
            rest = remainder;
        }
        Ok(kernel)
    }

    pub fn get(&self, name: &str) -> Result<&[KernelValue], TextKernelError> {
        self.variables.get(name).map(Vec::as_slice).ok_or_else(|| TextKernelError::Missing(name.to_string()))
    }

    fn numbers(&self, name: &str) -> Result<Vec<f64>, TextKernelError> {
        self.get(name)?
            .iter()
            .map(|v| match v {
                KernelValue::Number(x) => Ok(*x),
                KernelValue::Text(_) => Err(TextKernelError::Malformed(format!("{name} is not numeric"))),
            })
            .collect()
    }

    fn text(&self, name: &str) -> Result<String, TextKernelError> {
        match self.get(name)?.first() {
            Some(KernelValue::Text(s)) => Ok(s.clone()),
            _ => Err(TextKernelError::Malformed(format!("{name} is not a string"))),
        }
    }

    /// The rotation of TK frame `frame_name` relative to its RELATIVE frame, as the matrix that
    /// takes a vector's components in the RELATIVE frame to components in `frame_name`, plus the
    /// RELATIVE frame's name.
    ///
    /// SPICE (Frames Required Reading, "TK frames"): for ANGLES = (a1, a2, a3), AXES = (x1, x2,
    /// x3), the matrix from the TK frame to its RELATIVE frame is `[a1]x1 [a2]x2 [a3]x3`, where
    /// `[θ]i` is the frame rotation by θ about axis i. We return its transpose.
    pub fn tk_frame_rotation(&self, frame_name: &str) -> Result<(Matrix3<f64>, String), TextKernelError> {
        let id = self.numbers(&format!("FRAME_{frame_name}"))?;
        let id = *id.first().ok_or_else(|| TextKernelError::Missing(format!("FRAME_{frame_name}")))? as i64;
        let spec = self.text(&format!("TKFRAME_{id}_SPEC"))?;
        let relative = self.text(&format!("TKFRAME_{id}_RELATIVE"))?;
        let to_relative = match spec.as_str() {
            "ANGLES" => {
                let angles = self.numbers(&format!("TKFRAME_{id}_ANGLES"))?;
                let axes = self.numbers(&format!("TKFRAME_{id}_AXES"))?;
                let units = self.text(&format!("TKFRAME_{id}_UNITS"))?;
                let scale = match units.as_str() {
                    "RADIANS" => 1.0,
                    "DEGREES" => std::f64::consts::PI / 180.0,
                    "ARCMINUTES" => std::f64::consts::PI / (180.0 * 60.0),
                    "ARCSECONDS" => std::f64::consts::PI / (180.0 * 3600.0),
                    other => return Err(TextKernelError::Malformed(format!("unknown units {other}"))),
                };
                if angles.len() != 3 || axes.len() != 3 {
                    return Err(TextKernelError::Malformed("ANGLES and AXES need three values".into()));
                }
                let mut m = Matrix3::identity();
                for k in 0..3 {
                    let axis = axes[k] as usize;
                    if !(1..=3).contains(&axis) {
                        return Err(TextKernelError::Malformed(format!("axis {axis}")));
                    }
                    m *= frame_rotation(axis, angles[k] * scale);
                }
                m
            }
            "MATRIX" => {
                let v = self.numbers(&format!("TKFRAME_{id}_MATRIX"))?;
                if v.len() != 9 {
                    return Err(TextKernelError::Malformed("MATRIX needs nine values".into()));
                }
                // Column-major in the kernel, like SPICE's Fortran arrays.
                Matrix3::from_column_slice(&v)
            }
            other => return Err(TextKernelError::Malformed(format!("TK spec {other} not supported"))),
        };
        Ok((to_relative.transpose(), relative))
    }
}

fn parse_values(text: &str) -> Result<Vec<KernelValue>, TextKernelError> {
    let mut out = Vec::new();
    let mut chars = text.char_indices().peekable();
    while let Some(&(i, c)) = chars.peek() {
        if c.is_whitespace() || c == ',' {
            chars.next();
        } else if c == '\'' {
            chars.next();
            let mut s = String::new();
            loop {
                match chars.next() {
                    Some((_, '\'')) => {
                        if matches!(chars.peek(), Some((_, '\''))) {
                            chars.next();
                            s.push('\'');
                        } else {
                            break;
                        }
                    }
                    Some((_, ch)) => s.push(ch),
                    None => return Err(TextKernelError::Malformed("unterminated string".into())),
                }
            }
            out.push(KernelValue::Text(s));
        } else {
            let start = i;
            let mut end = text.len();
            while let Some(&(j, ch)) = chars.peek() {
                if ch.is_whitespace() || ch == ',' {
                    end = j;
                    break;
                }
                chars.next();
            }
            let token = text[start..end].replace(['D', 'd'], "E");
            let x = token
                .parse::<f64>()
                .map_err(|_| TextKernelError::Malformed(format!("bad number {:?}", &text[start..end])))?;
            out.push(KernelValue::Number(x));
        }
    }
    Ok(out)
}

/// `[θ]i` of SPICE: the matrix that re-expresses a vector in axes rotated by θ about axis i.
pub fn frame_rotation(axis: usize, angle_rad: f64) -> Matrix3<f64> {
    let (s, c) = angle_rad.sin_cos();
    match axis {
        1 => Matrix3::new(1.0, 0.0, 0.0, 0.0, c, s, 0.0, -s, c),
        2 => Matrix3::new(c, 0.0, -s, 0.0, 1.0, 0.0, s, 0.0, c),
        _ => Matrix3::new(c, s, 0.0, -s, c, 0.0, 0.0, 0.0, 1.0),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_assignments_strings_and_lists() {
        let k =
            TextKernel::parse("junk\n\\begindata\n A = ( 1.5 2D0, 3 )\n B = 'it''s'\n\\begintext\n C = 9\n").unwrap();
        assert_eq!(
            k.get("A").unwrap(),
            &[KernelValue::Number(1.5), KernelValue::Number(2.0), KernelValue::Number(3.0)]
        );
        assert_eq!(k.get("B").unwrap(), &[KernelValue::Text("it's".into())]);
        assert!(k.get("C").is_err());
    }
}
