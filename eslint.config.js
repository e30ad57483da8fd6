// ESLint for Cairn's browser modules (static/js) and the end-to-end tests (tests/e2e).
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
