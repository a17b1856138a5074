//! One object-safe interface over both forms and every backend, chosen by
//! name at run time (files, command lines, the simulator).

use crate::{
    CondensedLinearMpc, LinearMpc, MpcError, MpcSettings, MpcSolution, NonlinearMpc, Reference,
};
use sidestep_geometry::Obstacle;
use sidestep_robot::RobotModel;
use sidestep_solvers::{
    ClarabelQp, DenseQp, NlpSettings, NlpSolver, Panoc, QpSolver, Sqp, SqpMode,
};
use std::fmt;
use std::str::FromStr;

/// OSQP in the MPC: ADMM's tail converges slowly, so it stops at 1e-5 and
/// polishes (one solve of the identified active set), which measured as
/// exact as Clarabel at 1e-8 on the LMPC vectors and several times faster
/// than OSQP run to 1e-8.
#[cfg(feature = "osqp")]
const OSQP_MPC: sidestep_solvers::QpSettings = sidestep_solvers::QpSettings {
    eps_abs: 1e-5,
    eps_rel: 1e-5,
    max_iter: 4000,
    time_limit: None,
};

/// The condensed full SQP: the Hessian is refreshed in the first three
/// iterations only, then kept, so that later QPs reuse its factorisation
/// (N = 20 bench ticks: median 0.79 against 1.14 ms, the same solutions).
pub const SQP_DENSE: NlpSettings = NlpSettings {
    tolerance: 1e-6,
    max_iter: 300,
    time_limit: None,
    mode: SqpMode::Full,
    hessian_updates: Some(3),
    qp: sidestep_solvers::QpSettings {
        eps_abs: 1e-8,
        eps_rel: 1e-8,
        max_iter: 4000,
        time_limit: None,
    },
};

/// The two MPC forms of SPEC §5.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Form {
    /// LMPC, a QP.
    Linear,
    /// NMPC, an NLP.
    Nonlinear,
}

impl Form {
    /// `linear` or `nonlinear`.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Linear => "linear",
            Self::Nonlinear => "nonlinear",
        }
    }

    /// The backend used when none is named.
    #[must_use]
    pub fn default_backend(self) -> Backend {
        match self {
            Self::Linear => Backend::Dense,
            Self::Nonlinear => Backend::Sqp,
        }
    }
}

/// A solver backend by name (SPEC §6).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Backend {
    /// QP: Clarabel (always built).
    Clarabel,
    /// QP: OSQP (cargo feature `osqp`).
    Osqp,
    /// QP: the condensed LMPC on the dense dual active-set solver
    /// ([`CondensedLinearMpc`] on [`DenseQp`]; always built).
    Dense,
    /// NLP: SQP to convergence on Clarabel.
    Sqp,
    /// NLP: SQP, one real-time iteration per tick, on Clarabel.
    SqpRti,
    /// NLP: SQP to convergence on the condensed form (Gauss–Newton
    /// Hessian, [`DenseQp`]).
    SqpDense,
    /// NLP: SQP-RTI on the condensed form ([`DenseQp`]).
    SqpRtiDense,
    /// NLP: PANOC with an augmented Lagrangian (optimization_engine).
    Panoc,
    /// NLP: IPOPT (not built here).
    Ipopt,
}

impl Backend {
    /// All backends.
    pub const ALL: [Self; 9] = [
        Self::Clarabel,
        Self::Osqp,
        Self::Dense,
        Self::Sqp,
        Self::SqpRti,
        Self::SqpDense,
        Self::SqpRtiDense,
        Self::Panoc,
        Self::Ipopt,
    ];

    /// Its name in files.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Clarabel => "clarabel",
            Self::Osqp => "osqp",
            Self::Dense => "dense",
            Self::Sqp => "sqp",
            Self::SqpRti => "sqp-rti",
            Self::SqpDense => "sqp-dense",
            Self::SqpRtiDense => "sqp-rti-dense",
            Self::Panoc => "panoc",
            Self::Ipopt => "ipopt",
        }
    }

    /// The form it solves.
    #[must_use]
    pub fn form(self) -> Form {
        match self {
            Self::Clarabel | Self::Osqp | Self::Dense => Form::Linear,
            _ => Form::Nonlinear,
        }
    }

    /// Whether this build includes it.
    #[must_use]
    pub fn available(self) -> bool {
        let osqp = cfg!(feature = "osqp");
        match self {
            Self::Osqp => osqp,
            Self::Ipopt => false,
            _ => true,
        }
    }

    /// A tracker of this backend's form for `model` and `settings`.
    ///
    /// # Errors
    /// [`MpcError::Unavailable`] for a backend not compiled in; otherwise as
    /// the constructors.
    pub fn build(
        self,
        model: Box<dyn RobotModel>,
        settings: MpcSettings,
    ) -> Result<Box<dyn Tracker>, MpcError> {
        let nlp = NlpSettings::default();
        let rti = NlpSettings {
            mode: SqpMode::RealTime,
            ..nlp
        };
        Ok(match self {
            Self::Clarabel => Box::new(LinearMpc::<ClarabelQp>::new(model, settings)?),
            Self::Dense => Box::new(CondensedLinearMpc::<DenseQp>::new(model, settings)?),
            #[cfg(feature = "osqp")]
            Self::Osqp => Box::new(LinearMpc::<sidestep_solvers::OsqpQp>::with_qp_settings(
                model, settings, OSQP_MPC,
            )?),
            Self::Sqp => sqp::<ClarabelQp>(model, settings, nlp)?,
            Self::SqpRti => sqp::<ClarabelQp>(model, settings, rti)?,
            Self::SqpDense => sqp::<DenseQp>(model, settings, SQP_DENSE)?,
            Self::SqpRtiDense => sqp::<DenseQp>(model, settings, rti)?,
            Self::Panoc => {
                // 1e-5 keeps a solve in tens of milliseconds; the tests that
                // compare PANOC with SQP build it at 1e-7 themselves.
                let p = NlpSettings {
                    tolerance: 1e-5,
                    ..nlp
                };
                Box::new(NonlinearMpc::new(model, settings, Panoc::new(p)?)?)
            }
            #[allow(unreachable_patterns)]
            other => {
                return Err(MpcError::Unavailable {
                    backend: other.name(),
                    feature: match other {
                        Self::Osqp => {
                            "osqp (cargo build --features sidestep-cli/osqp; needs cmake)"
                        }
                        _ => "ipopt (not supported in this build: coinor-libipopt-dev is not used)",
                    },
                });
            }
        })
    }
}

/// An NMPC on SQP over the QP backend `Q`.
fn sqp<Q: QpSolver + 'static>(
    model: Box<dyn RobotModel>,
    settings: MpcSettings,
    nlp: NlpSettings,
) -> Result<Box<dyn Tracker>, MpcError> {
    Ok(Box::new(NonlinearMpc::new(
        model,
        settings,
        Sqp::<Q>::new(nlp)?,
    )?))
}

impl fmt::Display for Backend {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// An unknown backend name.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error(
    "unknown solver {0:?} (expected clarabel, osqp, dense, sqp, sqp-rti, sqp-dense, sqp-rti-dense, panoc or ipopt)"
)]
pub struct UnknownBackend(pub String);

impl FromStr for Backend {
    type Err = UnknownBackend;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::ALL
            .into_iter()
            .find(|b| b.name() == s)
            .ok_or_else(|| UnknownBackend(s.to_owned()))
    }
}

/// Either MPC form behind one object-safe interface.
pub trait Tracker: Send {
    /// The form.
    fn form(&self) -> Form;
    /// The backend's name.
    fn backend_name(&self) -> &'static str;
    /// The settings.
    fn settings(&self) -> &MpcSettings;
    /// Forgets the previous solution, so that the next solve starts cold.
    fn forget_warm_start(&mut self);
    /// One tick (see [`LinearMpc::solve`]).
    ///
    /// # Errors
    /// Bad input or a solver setup failure.
    fn solve(
        &mut self,
        x0: &[f64],
        reference: &Reference,
        obstacles: &[Obstacle],
    ) -> Result<&MpcSolution, MpcError>;
}

/// `Tracker` for an MPC type with inherent `backend`, `settings`,
/// `forget_warm_start` and `solve`.
macro_rules! tracker_impl {
    ($ty:ident<$p:ident: $bound:ident>, $form:expr) => {
        impl<$p: $bound> Tracker for $ty<$p> {
            fn form(&self) -> Form {
                $form
            }
            fn backend_name(&self) -> &'static str {
                self.backend().name()
            }
            fn settings(&self) -> &MpcSettings {
                $ty::settings(self)
            }
            fn forget_warm_start(&mut self) {
                $ty::forget_warm_start(self);
            }
            fn solve(
                &mut self,
                x0: &[f64],
                reference: &Reference,
                obstacles: &[Obstacle],
            ) -> Result<&MpcSolution, MpcError> {
                $ty::solve(self, x0, reference, obstacles)
            }
        }
    };
}

tracker_impl!(LinearMpc<S: QpSolver>, Form::Linear);
tracker_impl!(CondensedLinearMpc<S: QpSolver>, Form::Linear);
tracker_impl!(NonlinearMpc<B: NlpSolver>, Form::Nonlinear);
