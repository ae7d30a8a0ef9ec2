"""Skill criteria from demonstrations and the expert reward (paper Sec. 3.1-3.2, Eq. 11-18).

See :mod:`myocollab.skill.criteria` and :mod:`myocollab.skill.reward`.
"""

from myocollab.skill.criteria import SkillCriteria, extract_skill, score_trial
from myocollab.skill.reward import ExpertReward, RewardTerms, expert_reward_trace

__all__ = ["ExpertReward", "RewardTerms", "SkillCriteria", "expert_reward_trace", "extract_skill", "score_trial"]
