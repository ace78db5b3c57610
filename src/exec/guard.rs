//! Transition guards (`cond`): `In(state)`, the named guards the skills answer (`pieces_left(PSM1)`),
//! `holds(resource, arm)` from the locks, `true`/`false`, combined with `not`/`!`, `and`/`&&`, `or`/`||`.

use std::fmt;

use serde::Serialize;

use super::action::{Arm, ArmNameError};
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
    /// Under a schedule (`ps:schedule`): every bowl use before this arm's next one in the schedule's
    /// bowl sequence has dropped its piece (or given it up), so the arm may carry its piece there.
    BowlTurn(Arm),
    /// Under a schedule (`ps:schedule`): the schedule has this arm wait at home before its approach
    /// to its current piece (waiting at its drop spot would stand in an earlier cycle's way).
    WaitsHome(Arm),
}

/// The named guards a plan may use: name, and whether it takes an arm.
pub const NAMED_GUARDS: [(&str, bool); 6] = [
    ("pieces_left", true),
    ("throws_left", true),
    ("grasped_together", false),
    ("bowl_first", true),
    ("bowl_turn", true),
    ("waits_home", true),
];

impl fmt::Display for NamedGuard {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            NamedGuard::PiecesLeft(arm) => write!(f, "pieces_left({arm})"),
            NamedGuard::ThrowsLeft(arm) => write!(f, "throws_left({arm})"),
            NamedGuard::GraspedTogether => write!(f, "grasped_together()"),
            NamedGuard::BowlFirst(arm) => write!(f, "bowl_first({arm})"),
            NamedGuard::BowlTurn(arm) => write!(f, "bowl_turn({arm})"),
            NamedGuard::WaitsHome(arm) => write!(f, "waits_home({arm})"),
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

/// What is wrong with a `cond` (the loader puts it at the attribute's line and column).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum GuardError {
    #[error("unexpected `{found}` in guard `{text}`")]
    Unexpected { found: String, text: String },
    #[error("`{op}` at {at} in guard `{text}`: write `{op}{op}`")]
    SingleOperator { op: char, at: usize, text: String },
    #[error("the guard nests `not` and parentheses more than {MAX_GUARD_NESTING} deep")]
    TooDeep,
    #[error("missing `)`")]
    MissingClose,
    #[error("expected a guard, found `{found}`")]
    ExpectedGuard { found: String },
    #[error("the guard ends too early")]
    EndsEarly,
    #[error("`{name}` needs an argument list, e.g. `{name}()`")]
    NoArgumentList { name: String },
    #[error("`{name}(..)` takes names as arguments")]
    ArgumentNotAName { name: String },
    #[error("expected `,` or `)` in `{name}(..)`")]
    ExpectedCommaOrClose { name: String },
    #[error("`{name}` takes {expected} argument(s), got {got}")]
    Arity {
        name: String,
        expected: usize,
        got: usize,
    },
    #[error("`In({id})`: no state has id `{id}`")]
    NoSuchState { id: String },
    #[error(transparent)]
    Arm(#[from] ArmNameError),
    #[error("unknown guard `{name}` (known: In, holds, {})", named_guards())]
    Unknown { name: String },
}

/// The names of [`NAMED_GUARDS`], comma-separated.
fn named_guards() -> String {
    let known: Vec<&str> = NAMED_GUARDS.iter().map(|(n, _)| *n).collect();
    known.join(", ")
}

/// Parses a `cond`; `state` resolves the id inside `In(..)`. The error says what is wrong.
pub fn parse_guard(
    text: &str,
    state: &dyn Fn(&str) -> Option<StateIdx>,
) -> Result<Guard, GuardError> {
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
        Some(t) => Err(GuardError::Unexpected {
            found: t.to_string(),
            text: text.to_owned(),
        }),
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

fn tokenize(text: &str) -> Result<Vec<Token>, GuardError> {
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
                    return Err(GuardError::SingleOperator {
                        op: c,
                        at: i,
                        text: text.to_owned(),
                    });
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
            other => {
                return Err(GuardError::Unexpected {
                    found: other.to_string(),
                    text: text.to_owned(),
                })
            }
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

    fn or(&mut self) -> Result<Guard, GuardError> {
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

    fn and(&mut self) -> Result<Guard, GuardError> {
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
    fn deeper(&mut self) -> Result<(), GuardError> {
        self.depth += 1;
        if self.depth > MAX_GUARD_NESTING {
            return Err(GuardError::TooDeep);
        }
        Ok(())
    }

    fn not(&mut self) -> Result<Guard, GuardError> {
        if self.eat(&Token::Not) {
            self.deeper()?;
            let inner = self.not()?;
            self.depth -= 1;
            return Ok(Guard::Not(Box::new(inner)));
        }
        self.atom()
    }

    fn atom(&mut self) -> Result<Guard, GuardError> {
        let token = self.peek().cloned();
        self.pos += 1;
        match token {
            Some(Token::Open) => {
                self.deeper()?;
                let inner = self.or()?;
                if !self.eat(&Token::Close) {
                    return Err(GuardError::MissingClose);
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
            Some(other) => Err(GuardError::ExpectedGuard {
                found: other.to_string(),
            }),
            None => Err(GuardError::EndsEarly),
        }
    }

    fn args(&mut self, name: &str) -> Result<Vec<String>, GuardError> {
        let name = || name.to_owned();
        if !self.eat(&Token::Open) {
            return Err(GuardError::NoArgumentList { name: name() });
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
                _ => return Err(GuardError::ArgumentNotAName { name: name() }),
            }
            if self.eat(&Token::Close) {
                return Ok(args);
            }
            if !self.eat(&Token::Comma) {
                return Err(GuardError::ExpectedCommaOrClose { name: name() });
            }
        }
    }

    fn call(&self, name: &str, args: &[String]) -> Result<Guard, GuardError> {
        let arity = |n: usize| {
            if args.len() == n {
                Ok(())
            } else {
                Err(GuardError::Arity {
                    name: name.to_owned(),
                    expected: n,
                    got: args.len(),
                })
            }
        };
        let arm = |i: usize| args[i].parse::<Arm>();
        match name {
            "In" => {
                arity(1)?;
                (self.state)(&args[0])
                    .map(Guard::In)
                    .ok_or_else(|| GuardError::NoSuchState {
                        id: args[0].clone(),
                    })
            }
            "holds" => {
                arity(2)?;
                Ok(Guard::Holds {
                    resource: args[0].clone(),
                    arm: arm(1)?,
                })
            }
            "pieces_left" | "throws_left" | "bowl_first" | "bowl_turn" | "waits_home" => {
                arity(1)?;
                let arm = arm(0)?;
                Ok(Guard::Named(match name {
                    "pieces_left" => NamedGuard::PiecesLeft(arm),
                    "throws_left" => NamedGuard::ThrowsLeft(arm),
                    "bowl_turn" => NamedGuard::BowlTurn(arm),
                    "waits_home" => NamedGuard::WaitsHome(arm),
                    _ => NamedGuard::BowlFirst(arm),
                }))
            }
            "grasped_together" => {
                arity(0)?;
                Ok(Guard::Named(NamedGuard::GraspedTogether))
            }
            other => Err(GuardError::Unknown {
                name: other.to_owned(),
            }),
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
            let err = parse_guard(text, &states).unwrap_err().to_string();
            assert!(err.contains(needle), "{text}: {err}");
        }
    }

    /// The messages word for word, as plan authors (and `parsurg plan check`'s users) see them.
    #[test]
    fn every_error_reads_as_before() {
        for (text, message) in [
            ("In(c)", "`In(c)`: no state has id `c`"),
            (
                "pieces_lef(PSM1)",
                "unknown guard `pieces_lef` (known: In, holds, pieces_left, throws_left, \
                 grasped_together, bowl_first, bowl_turn, waits_home)",
            ),
            (
                "holds(r, ECM)",
                "`ECM` is not an arm (expected PSM1 … PSM9)",
            ),
            ("pieces_left()", "`pieces_left` takes 1 argument(s), got 0"),
            (
                "In(a) & In(b)",
                "`&` at 6 in guard `In(a) & In(b)`: write `&&`",
            ),
            ("(In(a)", "missing `)`"),
            ("In(a) In(b)", "unexpected `In` in guard `In(a) In(b)`"),
            ("In(a) # In(b)", "unexpected `#` in guard `In(a) # In(b)`"),
            ("In(a) and", "the guard ends too early"),
            ("and", "expected a guard, found `and`"),
            (
                "bowl_first",
                "`bowl_first` needs an argument list, e.g. `bowl_first()`",
            ),
            ("In(,)", "`In(..)` takes names as arguments"),
            ("In(a b)", "expected `,` or `)` in `In(..)`"),
            (
                &"not ".repeat(MAX_GUARD_NESTING + 1),
                "the guard nests `not` and parentheses more than 64 deep",
            ),
        ] {
            let err = parse_guard(text, &states).unwrap_err();
            assert_eq!(err.to_string(), message, "{text}");
        }
    }
}
