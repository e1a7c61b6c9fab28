"""Analyse the shipped crack sweep: ROC of the proposed FI vs the existing indicator, and AUC
against crack depth, operating condition and SNR.

    empt sweep examples/annulus_crack_sweep.toml --out crack-sweep --workers 2
    python examples/annulus_crack_report.py crack-sweep
"""
import sys

import empt


def main(out: str) -> None:
    table = empt.read_sweep(out)
    print(f"{table.num_rows} runs from {out}")
    for ind in ("fi", "fi_existing"):
        c = empt.roc(table, ind, "crack_depth")
        op = c.threshold_at(0.05)
        print(f"  {ind:>12}: AUC {c.auc:.3f}, at 5 % false alarms threshold {op.threshold:.4g} "
              f"detects {op.tpr:.0%}")
    for by in ("crack_depth", "condition", "snr_db"):
        res = empt.auc_by(table, by, "crack_depth")
        print(f"AUC by {by}:")
        for k, v in enumerate(res["by"]):
            print(f"  {v!s:>10}  fi {res['fi'][k]:.3f}  existing {res['fi_existing'][k]:.3f}")
    from empt.plotting import use_agg

    use_agg()
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(14, 4))
    empt.plot_roc(table, "crack_depth", ax=axes[0])
    empt.plot_auc_versus(table, "crack_depth", "crack_depth", ax=axes[1])
    empt.plot_auc_versus(table, "snr_db", "crack_depth", ax=axes[2])
    fig.tight_layout()
    fig.savefig(f"{out}/roc.png", dpi=110)
    print(f"wrote {out}/roc.png")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "crack-sweep")
