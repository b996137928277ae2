//! The one naga statement walker.
//!
//! In: a `naga::Block` (a function's body) or a `naga::Statement`. Out: the statements in
//! pre-order, nested blocks included, with their spans ([`for_each_statement`]); or the blocks a
//! statement holds directly ([`child_blocks`], [`child_blocks_mut`], for walkers that rebuild a
//! block as they go). Rules: the nesting statements are `Block`, `If` (accept, then reject),
//! `Switch` (each case's body, in order) and `Loop` (body, then continuing); a statement is
//! visited before the statements nested in it, and the blocks in that order.

use naga::{Block, Span, Statement, SwitchCase};

/// The blocks `stmt` holds directly, in the order they are walked.
pub(crate) fn child_blocks(stmt: &Statement) -> impl Iterator<Item = &Block> {
    let (a, b, cases): (Option<&Block>, Option<&Block>, &[SwitchCase]) = match stmt {
        Statement::Block(b) => (Some(b), None, &[]),
        Statement::If { accept, reject, .. } => (Some(accept), Some(reject), &[]),
        Statement::Switch { cases, .. } => (None, None, cases),
        Statement::Loop {
            body, continuing, ..
        } => (Some(body), Some(continuing), &[]),
        _ => (None, None, &[]),
    };
    a.into_iter().chain(b).chain(cases.iter().map(|c| &c.body))
}

/// [`child_blocks`], to change them.
#[cfg_attr(not(feature = "render"), allow(dead_code))]
pub(crate) fn child_blocks_mut(stmt: &mut Statement) -> impl Iterator<Item = &mut Block> {
    let (a, b, cases): (Option<&mut Block>, Option<&mut Block>, &mut [SwitchCase]) = match stmt {
        Statement::Block(b) => (Some(b), None, &mut []),
        Statement::If { accept, reject, .. } => (Some(accept), Some(reject), &mut []),
        Statement::Switch { cases, .. } => (None, None, cases),
        Statement::Loop {
            body, continuing, ..
        } => (Some(body), Some(continuing), &mut []),
        _ => (None, None, &mut []),
    };
    a.into_iter()
        .chain(b)
        .chain(cases.iter_mut().map(|c| &mut c.body))
}

/// Calls `f` on every statement of `block` and of the blocks nested in it, in pre-order, with
/// the statement's span.
pub(crate) fn for_each_statement(block: &Block, f: &mut dyn FnMut(&Statement, &Span)) {
    for (stmt, span) in block.span_iter() {
        f(stmt, span);
        for b in child_blocks(stmt) {
            for_each_statement(b, f);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn kill() -> Statement {
        Statement::Kill
    }

    fn block(stmts: Vec<Statement>) -> Block {
        let mut b = Block::new();
        for s in stmts {
            b.push(s, Span::default());
        }
        b
    }

    /// Names each statement by its kind, with a number for the `Kill`s that mark positions.
    fn order(b: &Block) -> Vec<String> {
        let mut out = Vec::new();
        let mut kills = 0;
        for_each_statement(b, &mut |s, _| {
            out.push(match s {
                Statement::Kill => {
                    kills += 1;
                    format!("kill{kills}")
                }
                Statement::Block(_) => "block".into(),
                Statement::If { .. } => "if".into(),
                Statement::Switch { .. } => "switch".into(),
                Statement::Loop { .. } => "loop".into(),
                Statement::Break => "break".into(),
                other => format!("{other:?}"),
            })
        });
        out
    }

    fn nested() -> Block {
        let mut exprs = naga::Arena::<naga::Expression>::new();
        let cond = exprs.append(
            naga::Expression::Literal(naga::Literal::Bool(true)),
            Span::default(),
        );
        let sel = exprs.append(
            naga::Expression::Literal(naga::Literal::I32(0)),
            Span::default(),
        );
        let case = |body| SwitchCase {
            value: naga::SwitchValue::Default,
            body,
            fall_through: false,
        };
        block(vec![
            kill(),
            Statement::If {
                condition: cond,
                accept: block(vec![kill(), Statement::Block(block(vec![kill()]))]),
                reject: block(vec![kill()]),
            },
            Statement::Switch {
                selector: sel,
                cases: vec![case(block(vec![kill()])), case(block(vec![kill()]))],
            },
            Statement::Loop {
                body: block(vec![kill(), Statement::Break]),
                continuing: block(vec![kill()]),
                break_if: None,
            },
            kill(),
        ])
    }

    #[test]
    fn statements_come_in_pre_order_with_every_nested_block() {
        assert_eq!(
            order(&nested()),
            [
                "kill1", "if", "kill2", "block", "kill3", "kill4", "switch", "kill5", "kill6",
                "loop", "kill7", "break", "kill8", "kill9"
            ]
        );
    }

    #[test]
    fn child_blocks_mut_reaches_the_same_blocks() {
        let mut b = nested();
        let lens: Vec<usize> = b
            .iter()
            .flat_map(|s| child_blocks(s).map(Block::len))
            .collect();
        assert_eq!(lens, [2, 1, 1, 1, 2, 1]);
        for s in b.iter_mut() {
            for c in child_blocks_mut(s) {
                c.push(Statement::Kill, Span::default());
            }
        }
        let grown: Vec<usize> = b
            .iter()
            .flat_map(|s| child_blocks(s).map(Block::len))
            .collect();
        assert_eq!(grown, [3, 2, 2, 2, 3, 2]);
    }
}
