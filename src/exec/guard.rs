//! Transition guards (`cond`): `In(state)`, the named guards the skills answer (`pieces_left(PSM1)`),
//! `holds(resource, arm)` from the locks, `true`/`false`, combined with `not`/`!`, `and`/`&&`, `or`/`||`.

use std::fmt;

use serde::Serialize;

use super::action::Arm;
use super::document::StateIdx;

/// A guard the skills evaluate against the world (documented in `models/plans/README.md`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(tag = "guard", content = "arm", rename_all = "snake_case")]
pub enum NamedGuard {
    /// The arm has an assigned piece not yet in the bowl (latest detections).
    PiecesLeft(Arm),
    /// The arm has an assigned throw not yet completed.
    ThrowsLeft(Arm),
    /// Every arm's latest jaw close on a piece happened at the same sim time, and each still holds it.
    GraspedTogether,
    /// In a tie, this arm goes to the bowl first: it is nearer the bowl's midpoint, or equally near
    /// and the trial's seeded RNG picked it (one draw per tie, so exactly one arm is first).
    BowlFirst(Arm),
}

/// The named guards a plan may use: name, and whether it takes an arm.
pub const NAMED_GUARDS: [(&str, bool); 4] = [
    ("pieces_left", true),
    ("throws_left", true),
    ("grasped_together", false),
    ("bowl_first", true),
];

impl fmt::Display for NamedGuard {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            NamedGuard::PiecesLeft(arm) => write!(f, "pieces_left({arm})"),
            NamedGuard::ThrowsLeft(arm) => write!(f, "throws_left({arm})"),
            NamedGuard::GraspedTogether => write!(f, "grasped_together()"),
            NamedGuard::BowlFirst(arm) => write!(f, "bowl_first({arm})"),
        }
    }
}

/// A parsed `cond`.
#[derive(Debug, Clone, PartialEq)]
pub enum Guard {
    Const(bool),
    /// `In(id)`: the state is in the active configuration.
    In(StateIdx),
    /// `holds(resource, arm)`: the arm holds the resource lock (not merely queued).
    Holds {
        resource: String,
        arm: Arm,
    },
    Named(NamedGuard),
    Not(Box<Guard>),
    And(Vec<Guard>),
    Or(Vec<Guard>),
}

impl Guard {
    /// Evaluates the guard; `leaf` answers `In`, `Holds` and the named guards.
    pub fn eval<E>(&self, leaf: &mut impl FnMut(&Guard) -> Result<bool, E>) -> Result<bool, E> {
        Ok(match self {
            Guard::Const(b) => *b,
            Guard::Not(g) => !g.eval(leaf)?,
            Guard::And(gs) => {
                for g in gs {
                    if !g.eval(leaf)? {
                        return Ok(false);
                    }
                }
                true
            }
            Guard::Or(gs) => {
                for g in gs {
                    if g.eval(leaf)? {
                        return Ok(true);
                    }
                }
                false
            }
            leafy => leaf(leafy)?,
        })
    }
}

/// Parses a `cond`; `state` resolves the id inside `In(..)`. The error says what is wrong.
pub fn parse_guard(text: &str, state: &dyn Fn(&str) -> Option<StateIdx>) -> Result<Guard, String> {
    let tokens = tokenize(text)?;
    let mut parser = Parser {
        tokens,
        pos: 0,
        state,
        depth: 0,
    };
    let guard = parser.or()?;
    match parser.tokens.get(parser.pos) {
        None => Ok(guard),
        Some(t) => Err(format!("unexpected `{t}` in guard `{text}`")),
    }
}

#[derive(Debug, Clone, PartialEq)]
enum Token {
    Ident(String),
    Open,
    Close,
    Comma,
    Not,
    And,
    Or,
}

impl fmt::Display for Token {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Token::Ident(s) => write!(f, "{s}"),
            Token::Open => write!(f, "("),
            Token::Close => write!(f, ")"),
            Token::Comma => write!(f, ","),
            Token::Not => write!(f, "not"),
            Token::And => write!(f, "and"),
            Token::Or => write!(f, "or"),
        }
    }
}

fn tokenize(text: &str) -> Result<Vec<Token>, String> {
    let mut tokens = Vec::new();
    let mut chars = text.char_indices().peekable();
    while let Some((i, c)) = chars.next() {
        match c {
            c if c.is_whitespace() => {}
            '(' => tokens.push(Token::Open),
            ')' => tokens.push(Token::Close),
            ',' => tokens.push(Token::Comma),
            '!' => tokens.push(Token::Not),
            '&' | '|' => {
                if chars.next_if(|&(_, d)| d == c).is_none() {
                    return Err(format!("`{c}` at {i} in guard `{text}`: write `{c}{c}`"));
                }
                tokens.push(if c == '&' { Token::And } else { Token::Or });
            }
            c if c.is_ascii_alphanumeric() || c == '_' => {
                let mut word = c.to_string();
                while let Some((_, d)) =
                    chars.next_if(|&(_, d)| d.is_ascii_alphanumeric() || d == '_')
                {
                    word.push(d);
                }
                tokens.push(match word.as_str() {
                    "not" => Token::Not,
                    "and" => Token::And,
                    "or" => Token::Or,
                    _ => Token::Ident(word),
                });
            }
            other => return Err(format!("unexpected `{other}` in guard `{text}`")),
        }
    }
    Ok(tokens)
}

/// How deep `not` and parentheses may nest in one guard (the parser, evaluation and printing recurse
/// that deep, so no file can exhaust the stack).
pub const MAX_GUARD_NESTING: usize = 64;

struct Parser<'a> {
    tokens: Vec<Token>,
    pos: usize,
    state: &'a dyn Fn(&str) -> Option<StateIdx>,
    /// `not`s and `(`s open around the current token.
    depth: usize,
}

impl Parser<'_> {
    fn peek(&self) -> Option<&Token> {
        self.tokens.get(self.pos)
    }

    fn eat(&mut self, token: &Token) -> bool {
        let hit = self.peek() == Some(token);
        if hit {
            self.pos += 1;
        }
        hit
    }

    fn or(&mut self) -> Result<Guard, String> {
        let mut terms = vec![self.and()?];
        while self.eat(&Token::Or) {
            terms.push(self.and()?);
        }
        Ok(if terms.len() == 1 {
            terms.remove(0)
        } else {
            Guard::Or(terms)
        })
    }

    fn and(&mut self) -> Result<Guard, String> {
        let mut terms = vec![self.not()?];
        while self.eat(&Token::And) {
            terms.push(self.not()?);
        }
        Ok(if terms.len() == 1 {
            terms.remove(0)
        } else {
            Guard::And(terms)
        })
    }

    /// Counts one more level of nesting, refusing past [`MAX_GUARD_NESTING`].
    fn deeper(&mut self) -> Result<(), String> {
        self.depth += 1;
        if self.depth > MAX_GUARD_NESTING {
            return Err(format!(
                "the guard nests `not` and parentheses more than {MAX_GUARD_NESTING} deep"
            ));
        }
        Ok(())
    }

    fn not(&mut self) -> Result<Guard, String> {
        if self.eat(&Token::Not) {
            self.deeper()?;
            let inner = self.not()?;
            self.depth -= 1;
            return Ok(Guard::Not(Box::new(inner)));
        }
        self.atom()
    }

    fn atom(&mut self) -> Result<Guard, String> {
        let token = self.peek().cloned();
        self.pos += 1;
        match token {
            Some(Token::Open) => {
                self.deeper()?;
                let inner = self.or()?;
                if !self.eat(&Token::Close) {
                    return Err("missing `)`".into());
                }
                self.depth -= 1;
                Ok(inner)
            }
            Some(Token::Ident(name)) if name == "true" => Ok(Guard::Const(true)),
            Some(Token::Ident(name)) if name == "false" => Ok(Guard::Const(false)),
            Some(Token::Ident(name)) => {
                let args = self.args(&name)?;
                self.call(&name, &args)
            }
            Some(other) => Err(format!("expected a guard, found `{other}`")),
            None => Err("the guard ends too early".into()),
        }
    }

    fn args(&mut self, name: &str) -> Result<Vec<String>, String> {
        if !self.eat(&Token::Open) {
            return Err(format!("`{name}` needs an argument list, e.g. `{name}()`"));
        }
        let mut args = Vec::new();
        if self.eat(&Token::Close) {
            return Ok(args);
        }
        loop {
            match self.peek().cloned() {
                Some(Token::Ident(a)) => {
                    self.pos += 1;
                    args.push(a);
                }
                _ => return Err(format!("`{name}(..)` takes names as arguments")),
            }
            if self.eat(&Token::Close) {
                return Ok(args);
            }
            if !self.eat(&Token::Comma) {
                return Err(format!("expected `,` or `)` in `{name}(..)`"));
            }
        }
    }

    fn call(&self, name: &str, args: &[String]) -> Result<Guard, String> {
        let arity = |n: usize| {
            if args.len() == n {
                Ok(())
            } else {
                Err(format!(
                    "`{name}` takes {n} argument(s), got {}",
                    args.len()
                ))
            }
        };
        let arm = |i: usize| args[i].parse::<Arm>().map_err(|e| e.to_string());
        match name {
            "In" => {
                arity(1)?;
                (self.state)(&args[0])
                    .map(Guard::In)
                    .ok_or_else(|| format!("`In({})`: no state has id `{}`", args[0], args[0]))
            }
            "holds" => {
                arity(2)?;
                Ok(Guard::Holds {
                    resource: args[0].clone(),
                    arm: arm(1)?,
                })
            }
            "pieces_left" | "throws_left" | "bowl_first" => {
                arity(1)?;
                let arm = arm(0)?;
                Ok(Guard::Named(match name {
                    "pieces_left" => NamedGuard::PiecesLeft(arm),
                    "throws_left" => NamedGuard::ThrowsLeft(arm),
                    _ => NamedGuard::BowlFirst(arm),
                }))
            }
            "grasped_together" => {
                arity(0)?;
                Ok(Guard::Named(NamedGuard::GraspedTogether))
            }
            other => {
                let known: Vec<&str> = NAMED_GUARDS.iter().map(|(n, _)| *n).collect();
                Err(format!(
                    "unknown guard `{other}` (known: In, holds, {})",
                    known.join(", ")
                ))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn states(id: &str) -> Option<StateIdx> {
        ["a", "b"].iter().position(|s| *s == id)
    }

    #[test]
    fn precedence_is_not_and_or() {
        let g = parse_guard("not In(a) and pieces_left(PSM1) || In(b)", &states).unwrap();
        let expected = Guard::Or(vec![
            Guard::And(vec![
                Guard::Not(Box::new(Guard::In(0))),
                Guard::Named(NamedGuard::PiecesLeft(Arm::PSM1)),
            ]),
            Guard::In(1),
        ]);
        assert_eq!(g, expected);
    }

    #[test]
    fn evaluation_short_circuits() {
        let g = parse_guard("false && bowl_first(PSM2)", &states).unwrap();
        let mut asked = 0;
        let value = g
            .eval(&mut |_| -> Result<bool, ()> {
                asked += 1;
                Ok(true)
            })
            .unwrap();
        assert!(!value);
        assert_eq!(asked, 0);
    }

    #[test]
    fn errors_name_the_problem() {
        for (text, needle) in [
            ("In(c)", "no state has id `c`"),
            ("pieces_lef(PSM1)", "unknown guard `pieces_lef`"),
            ("pieces_left(PSM0)", "not an arm"),
            ("pieces_left()", "takes 1 argument"),
            ("In(a) & In(b)", "write `&&`"),
            ("(In(a)", "missing `)`"),
            ("In(a) In(b)", "unexpected `In`"),
        ] {
            let err = parse_guard(text, &states).unwrap_err();
            assert!(err.contains(needle), "{text}: {err}");
        }
    }
}
