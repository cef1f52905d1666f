"""Decision trees as seed 000 uses them: entropy splits (C4.5's information gain, eq. 8–14), pruned on data held out
from training, evaluated by stratified 10-fold cross-validation with a confusion matrix and a recognition rate."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray
from sklearn.metrics import confusion_matrix
from sklearn.model_selection import StratifiedKFold, train_test_split
from sklearn.tree import DecisionTreeClassifier


def fit_pruned_tree(x: ArrayLike, y: ArrayLike, *, holdout_fraction: float = 0.25,
                    seed: int = 0) -> DecisionTreeClassifier:
    """Grow an entropy tree on part of the data, choose the cost-complexity pruning level that is most accurate on the
    held-out rest (replace a subtree by a leaf when that does not hurt held-out accuracy), refit on all data."""
    X = np.asarray(x, dtype=float)
    Y = np.asarray(y)
    classes, counts = np.unique(Y, return_counts=True)
    n_hold = int(np.ceil(len(Y) * holdout_fraction))
    can_hold_out = counts.min() >= 2 and n_hold >= len(classes) and len(Y) - n_hold >= len(classes)
    if not can_hold_out:
        return DecisionTreeClassifier(criterion="entropy", random_state=seed).fit(X, Y)
    xa, xb, ya, yb = train_test_split(X, Y, test_size=holdout_fraction, stratify=Y, random_state=seed)
    path = DecisionTreeClassifier(criterion="entropy", random_state=seed).cost_complexity_pruning_path(xa, ya)
    best_alpha, best_acc = 0.0, -1.0
    for alpha in np.unique(path.ccp_alphas):
        t = DecisionTreeClassifier(criterion="entropy", ccp_alpha=float(alpha), random_state=seed).fit(xa, ya)
        acc = float((t.predict(xb) == yb).mean())
        if acc >= best_acc:  # ties go to the larger alpha: the smaller tree
            best_alpha, best_acc = float(alpha), acc
    return DecisionTreeClassifier(criterion="entropy", ccp_alpha=best_alpha, random_state=seed).fit(X, Y)


@dataclass
class Evaluation:
    labels: list[str]
    confusion: NDArray[np.int64]  # rows: true, columns: predicted, in ``labels`` order
    recognition_rate: float
    predictions: list[str] = field(default_factory=list)

    def table(self) -> str:
        """The confusion matrix as the seed prints it (a, b, c … columns; one row per true class)."""
        letters = [chr(ord("a") + i) for i in range(len(self.labels))]
        lines = ["\t".join(letters)]
        for i, row in enumerate(self.confusion):
            lines.append("\t".join(str(int(v)) for v in row) + f"\t{letters[i]} = {self.labels[i]}")
        return "\n".join(lines)


def cross_validate(x: ArrayLike, y: ArrayLike, *, folds: int = 10, seed: int = 0) -> Evaluation:
    """Stratified k-fold CV: every instance predicted by a tree that never saw it."""
    X = np.asarray(x, dtype=float)
    Y = np.asarray([str(v) for v in np.asarray(y)])
    labels = sorted(set(Y.tolist()))
    fewest = int(min(np.unique(Y, return_counts=True)[1]))
    if fewest < 2:
        raise ValueError(f"cross-validation needs at least 2 instances of every class; one class has {fewest}")
    k = min(folds, fewest)
    pred = np.empty(len(Y), dtype=object)
    for train, test in StratifiedKFold(n_splits=k, shuffle=True, random_state=seed).split(X, Y):
        pred[test] = fit_pruned_tree(X[train], Y[train], seed=seed).predict(X[test])
    cm = confusion_matrix(Y, pred.astype(str), labels=labels)
    return Evaluation(labels, cm.astype(np.int64), float(np.trace(cm) / cm.sum()), pred.astype(str).tolist())


def holdout_evaluate(x_train: ArrayLike, y_train: ArrayLike, x_test: ArrayLike, y_test: ArrayLike, *,
                     seed: int = 0) -> Evaluation:
    """Train on one set of instances, test on instances never seen in training."""
    Yt = np.asarray([str(v) for v in np.asarray(y_test)])
    Ya = np.asarray([str(v) for v in np.asarray(y_train)])
    labels = sorted(set(Ya.tolist()) | set(Yt.tolist()))
    tree = fit_pruned_tree(x_train, Ya, seed=seed)
    pred = tree.predict(np.asarray(x_test, dtype=float)).astype(str)
    cm = confusion_matrix(Yt, pred, labels=labels)
    return Evaluation(labels, cm.astype(np.int64), float(np.trace(cm) / cm.sum()), pred.tolist())
