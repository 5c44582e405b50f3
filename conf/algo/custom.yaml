# A plug-in target rule of your own (shepherding.algorithms.plugin): algo.rule=module:function
# and algo.version=<text you bump whenever the rule's results change>. Trials are named,
# keyed and stored as module:function@version; v_k2..v_k4 are the paper's. Reference
# back end only. alpha reaches the rule as params.alpha.
name: ${algo.rule}@${algo.version}
rule: ???
version: ???
alpha: 1.0
