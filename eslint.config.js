// ESLint for Cairn's browser modules (static/js), the end-to-end tests (tests/e2e) and the unit
// tests of the page's pure modules (tests/unit, run by node --test).
import js from "@eslint/js";
import globals from "globals";

export default [
  { ignores: ["static/vendor/**", "node_modules/**", "target/**"] },
  js.configs.recommended,
  {
    files: ["static/js/**/*.js"],
    ignores: ["static/js/vendor/**"],
    languageOptions: { ecmaVersion: 2023, sourceType: "module", globals: globals.browser },
  },
  {
    // Node test files; the callbacks they pass to page.evaluate run in the browser.
    files: ["tests/e2e/**/*.mjs"],
    languageOptions: { ecmaVersion: 2023, sourceType: "module", globals: { ...globals.node, ...globals.browser } },
  },
  {
    files: ["tests/unit/**/*.mjs"],
    languageOptions: { ecmaVersion: 2023, sourceType: "module", globals: globals.node },
  },
  {
    rules: {
      "prefer-const": "error",
      "no-var": "error",
      eqeqeq: "error",
      "no-unused-vars": ["error", { argsIgnorePattern: "^_" }],
      quotes: ["error", "double", { avoidEscape: true }],
      "max-len": ["error", { code: 130, ignoreUrls: true, ignoreStrings: true, ignoreTemplateLiterals: true }],
    },
  },
];
