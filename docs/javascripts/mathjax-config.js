// MathJax 3 reads this object when its script loads (the next script on every page).
// pymdownx.arithmatex (generic mode) wraps each equation in a span or div of class
// "arithmatex" with \( \) or \[ \] delimiters; only those are typeset.
window.MathJax = {
  tex: {
    inlineMath: [["\\(", "\\)"]],
    displayMath: [["\\[", "\\]"]],
    processEscapes: true,
    processEnvironments: true,
  },
  options: {
    ignoreHtmlClass: ".*|",
    processHtmlClass: "arithmatex",
  },
};
