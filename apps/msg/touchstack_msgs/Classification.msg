# Result of a classifier: a score per candidate label and the decision.
# Single-label classifiers set label to the winner ("" when the input was rejected as "something else");
# multi-label classifiers (e.g. one SVM per haptic adjective) set positive[i] per label and may leave label empty.

std_msgs/Header header
# model that produced the result (name or file)
string classifier
string[] labels
# one score per label: probability in [0, 1] or a signed decision value, as the classifier states
float64[] scores
bool[] positive
string label
float64 confidence
